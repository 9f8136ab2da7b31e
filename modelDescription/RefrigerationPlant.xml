<?xml version="1.0" encoding="UTF-8"?>
<!-- RefrigerationPlant: R404A one-stage vapour-compression cycle of the rebuilt PID2018 benchmark
(a reconstruction, not the original plant): moving-boundary evaporator (two-phase, superheated) and
condenser (superheated, two-phase, subcooled), lumped walls, counter-flow secondary fluxes, static
compressor and valve; a stiff Rosenbrock-W integrator (ROS34PW2) with error control inside each
communication step.

Initialization: at fmi2ExitInitializationMode (or on the first output read in Initialization Mode)
the plant starts at the steady state for the inputs and parameters set then (damped Newton with the
charge condition). Outputs read after fmi2DoStep are computed from the state and the inputs held
during that step; the dependencies below list the inputs an output depends on directly.

Zone switching (McKinley & Alleyne 2008): when the evaporator's superheated zone vanishes the
evaporator becomes all two-phase (TSH reads 0 while its outlet is wet; a wide-open valve, Av = 100
and N = 30 held, floods it and the run goes on with a warning) and switches back when the outlet
dries out; the switches conserve refrigerant mass and energy. Outside the region of validity (a
condenser zone vanishing, a flooded outlet as wet as the inlet, properties out of range, as with
Av = 10, N = 50 and Tc_sec_in = 60 degC held) fmi2DoStep returns fmi2Discard with terminated = true,
lastSuccessfulTime and a log line naming the cause and the time. The parameter tol is used unless
only fmi2SetupExperiment gives a tolerance. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="RefrigerationPlant"
  guid="{f743daef-ec7c-4e3a-9e57-506ee2f3ad69}"
  description="R404A refrigeration cycle, moving-boundary heat exchangers (PID2018 benchmark reconstruction)"
  generationTool="pid2018-lffc fmu-plant 0.1.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="RefrigerationPlant"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="%"><BaseUnit factor="0.01"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/></Unit>
    <Unit name="g/s"><BaseUnit kg="1" s="-1" factor="0.001"/></Unit>
    <Unit name="bar"><BaseUnit kg="1" m="-1" s="-2" factor="100000"/></Unit>
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
    <Unit name="W/K"><BaseUnit kg="1" m="2" s="-3" K="-1"/></Unit>
    <Unit name="W/(m2.K)"><BaseUnit kg="1" s="-3" K="-1"/></Unit>
    <Unit name="J/K"><BaseUnit kg="1" m="2" s="-2" K="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="cm3"><BaseUnit m="3" factor="1e-06"/></Unit>
    <Unit name="mm2"><BaseUnit m="2" factor="1e-06"/></Unit>
    <Unit name="1"><BaseUnit/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Temperature"><Real quantity="ThermodynamicTemperature" unit="degC"/></SimpleType>
    <SimpleType name="TemperatureDifference"><Real quantity="ThermodynamicTemperature" unit="K" relativeQuantity="true"/></SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logStatusDiscard" description="discarded steps: a zone vanishing, properties out of range"/>
    <Category name="logStatusError" description="errors"/>
    <Category name="logEvents" description="initialization"/>
    <Category name="logFMICalls" description="trace of the FMI calls"/>
    <Category name="logAll" description="everything"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1200.0" stepSize="1.0"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="Av" valueReference="1" description="valve opening (saturated to [10, 100] inside the plant)" causality="input" variability="continuous">
      <Real unit="%" start="48.79"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="N" valueReference="2" description="compressor speed (saturated to [30, 50] inside the plant)" causality="input" variability="continuous">
      <Real unit="Hz" start="36.45"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="Tc_sec_in" valueReference="3" description="condenser secondary (air) inlet temperature" causality="input" variability="continuous">
      <Real declaredType="Temperature" unit="degC" min="-30.0" max="90.0" start="30.0"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="mc_sec" valueReference="4" description="condenser secondary mass flow" causality="input" variability="continuous">
      <Real unit="g/s" start="150.0"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="Pc_sec_in" valueReference="5" description="condenser secondary inlet pressure (properties taken at 1 bar; no effect)" causality="input" variability="continuous">
      <Real unit="bar" start="1.0"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="Te_sec_in" valueReference="6" description="evaporator secondary (propylene glycol 60 %) inlet temperature" causality="input" variability="continuous">
      <Real declaredType="Temperature" unit="degC" min="-50.0" max="30.0" start="-20.0"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="me_sec" valueReference="7" description="evaporator secondary mass flow" causality="input" variability="continuous">
      <Real unit="g/s" start="64.503"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="Pe_sec_in" valueReference="8" description="evaporator secondary inlet pressure (properties taken at 1 bar; no effect)" causality="input" variability="continuous">
      <Real unit="bar" start="1.0"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="Tsurr" valueReference="9" description="surroundings temperature of the compressor shell" causality="input" variability="continuous">
      <Real declaredType="Temperature" unit="degC" min="-50.0" max="80.0" start="25.0"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="Tsec_evap_out" valueReference="101" description="outlet temperature of the evaporator secondary flux" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Temperature" unit="degC"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="TSH" valueReference="102" description="superheat at the evaporator outlet (from the dew temperature)" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="TemperatureDifference" unit="K" relativeQuantity="true"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="Pe" valueReference="103" description="evaporating pressure" causality="output" variability="continuous" initial="calculated">
      <Real unit="bar"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="Pc" valueReference="104" description="condensing pressure" causality="output" variability="continuous" initial="calculated">
      <Real unit="bar"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="m_ref" valueReference="105" description="refrigerant mass flow through the compressor" causality="output" variability="continuous" initial="calculated">
      <Real unit="g/s"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="Q_evap" valueReference="106" description="cooling power (heat taken from the evaporator secondary flux)" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="Q_cond" valueReference="107" description="heat given to the condenser secondary flux" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="W_comp" valueReference="108" description="compressor power given to the refrigerant" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="Q_loss" valueReference="109" description="compressor shell heat loss to the surroundings" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="COP" valueReference="110" description="coefficient of performance Q_evap / W_comp" causality="output" variability="continuous" initial="calculated">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="Tc_sec_out" valueReference="111" description="outlet temperature of the condenser secondary flux" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Temperature" unit="degC"/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="charge" valueReference="112" description="refrigerant mass in the two heat exchangers" causality="output" variability="continuous" initial="calculated">
      <Real unit="kg"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="L_evap_tp" valueReference="113" description="evaporator two-phase zone length" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="L_evap_sh" valueReference="114" description="evaporator superheated zone length" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="L_cond_sh" valueReference="115" description="condenser superheated zone length" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="L_cond_tp" valueReference="116" description="condenser two-phase zone length" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="L_cond_sc" valueReference="117" description="condenser subcooled zone length" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="m_valve" valueReference="118" description="refrigerant mass flow through the expansion valve" causality="output" variability="continuous" initial="calculated">
      <Real unit="g/s"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="T_dis" valueReference="119" description="compressor discharge temperature before the shell loss" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Temperature" unit="degC"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="ua_evap_sec" valueReference="201" description="evaporator glycol-side conductance, whole length (calibrated)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/K" min="0" start="24.0977716636921"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="ua_cond_sec" valueReference="202" description="condenser air-side conductance, whole coil (effective, finned)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/K" min="0" start="800"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="alpha_evap_tp" valueReference="203" description="evaporator refrigerant-side coefficient, two-phase zone" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m2.K)" min="0" start="1500"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="alpha_evap_sh" valueReference="204" description="evaporator refrigerant-side coefficient, superheated zone" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m2.K)" min="0" start="100"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="alpha_cond_sh" valueReference="205" description="condenser refrigerant-side coefficient, superheated zone" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m2.K)" min="0" start="160"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="alpha_cond_tp" valueReference="206" description="condenser refrigerant-side coefficient, two-phase zone" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m2.K)" min="0" start="2000"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="alpha_cond_sc" valueReference="207" description="condenser refrigerant-side coefficient, subcooled zone" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m2.K)" min="0" start="300"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="displacement" valueReference="208" description="compressor displacement per revolution (calibrated)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="cm3" min="0" start="37.17083879426605"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="valve_cv" valueReference="209" description="valve flow coefficient of m = Cv (Av/100) sqrt(rho (Pc - Pe)) (calibrated)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="mm2" min="0" start="0.2169669722786503"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="refrigerant_charge" valueReference="210" description="refrigerant charge of the two heat exchangers (calibrated)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0" start="0.3134631837554777"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="ua_shell" valueReference="211" description="compressor shell conductance to the surroundings" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/K" min="0" start="0.3"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="wall_capacity_evap" valueReference="212" description="heat capacity of the evaporator tube wall (the glycol is modelled as transport)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/K" min="0" start="699.7033697891528"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="wall_capacity_cond" valueReference="213" description="heat capacity of the condenser coil (tube and fins)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/K" min="0" start="5400"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="tol" valueReference="214" description="relative tolerance of the integrator inside a communication step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="1e-12" max="0.01" start="1e-06"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="factor_evap_heat_transfer" valueReference="215" description="uncertainty factor on every evaporator conductance (alpha_evap_tp, alpha_evap_sh, ua_evap_sec); 1 = the calibrated plant, for robustness studies" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.2" max="5" start="1"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="factor_cond_heat_transfer" valueReference="216" description="uncertainty factor on every condenser conductance (alpha_cond_sh, alpha_cond_tp, alpha_cond_sc, ua_cond_sec); 1 = the calibrated plant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.2" max="5" start="1"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="factor_valve_cv" valueReference="217" description="uncertainty factor on the valve flow coefficient valve_cv; 1 = the calibrated plant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.2" max="5" start="1"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="factor_eta_v" valueReference="218" description="uncertainty factor on the compressor's volumetric efficiency (its flow at a given N and pressure ratio); 1 = the calibrated plant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.2" max="5" start="1"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="factor_eta_is" valueReference="219" description="uncertainty factor on the compressor's isentropic efficiency (shaft power, discharge enthalpy); 1 = the calibrated plant" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.2" max="5" start="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies="2"/>
      <Unknown index="15" dependencies="6 7"/>
      <Unknown index="16" dependencies="3 4"/>
      <Unknown index="17" dependencies="2"/>
      <Unknown index="18" dependencies="9"/>
      <Unknown index="19" dependencies="2 6 7"/>
      <Unknown index="20" dependencies="3 4"/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
      <Unknown index="24" dependencies=""/>
      <Unknown index="25" dependencies=""/>
      <Unknown index="26" dependencies=""/>
      <Unknown index="27" dependencies="1"/>
      <Unknown index="28" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
