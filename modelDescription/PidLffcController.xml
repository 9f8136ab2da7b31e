<?xml version="1.0" encoding="UTF-8"?>
<!-- PidLffcController: PID2018 feedback controllers (C1, C2, PI*) with learning feedforward (LFFC).

Timing: the controller samples at t = startTime + k Ts. fmi2DoStep(t_k, h) with h = q Ts takes the
q samples t_k, ..., t_k + (q-1) Ts with the inputs held at their values set before the call, and
afterwards the outputs are the command of the last of these samples. With h = Ts (stepSize) the
outputs after fmi2DoStep(t_k, Ts) are u(t_k), computed from the inputs set at t_k: a controller-first
Gauss-Seidel master sets y(t_k), steps the controller, reads u(t_k) and holds it on the plant over
[t_k, t_k + Ts), which is sample-and-hold without extra delay. Steps need not be multiples of Ts
(a halved step, a last partial step): a step takes every instant start + k Ts in [t, t + h) not yet
taken, with the inputs held over the step, so an instant strictly inside a step is sampled with the
inputs of t (a warning says so once); a step that would skip an instant, or cover more than 1e6, is
refused with fmi2Error. In Initialization Mode the outputs are computed on demand from the current
inputs: they are the command the first fmi2DoStep will output if the inputs do not change.

Learning: with lffc > 0 and memory_file set, the learned feedforward is loaded at initialization
(missing file = first trial; corrupt, truncated or mismatched file = fmi2Error, file untouched) and,
with learn = true, the next feedforward u_F + gamma H(u_C) is written atomically at fmi2Terminate
after a completed trial (lffc = 3: the norm-optimal update from the trial's tracking error through
the closed-loop model of model_file, by default resources/c1_closed_loop.json). A trial stopped
early leaves the file as it was (warning). -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="PidLffcController"
  guid="{8d5f3c2e-4b1a-4e8f-9c37-2a6d1f0b7e41}"
  description="PID2018 benchmark controllers C1 (decentralized PID), C2 (multivariable PID), PI* with B-spline or low-pass learning feedforward (reconstruction). Timing: samples at t = startTime + k Ts; fmi2DoStep(t_k, Ts) computes u(t_k) from the inputs set at t_k, so read the outputs after the controller&apos;s step and hold them on the plant over [t_k, t_k + Ts) (controller-first Gauss-Seidel: sample-and-hold without extra delay); a step of q Ts takes q samples with held inputs and outputs the last; a step off the sample grid takes the instants it covers with the inputs at its start (warned once)."
  generationTool="pid2018-lffc fmu-controller 0.1.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="PidLffcController"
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
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="%/K"><BaseUnit K="-1" factor="0.01"/></Unit>
    <Unit name="Hz/K"><BaseUnit s="-1" K="-1"/></Unit>
    <Unit name="1/K2"><BaseUnit K="-2"/></Unit>
    <Unit name="1/%2"><BaseUnit factor="10000"/></Unit>
    <Unit name="1/Hz2"><BaseUnit s="2"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Temperature"><Real quantity="ThermodynamicTemperature" unit="degC"/></SimpleType>
    <SimpleType name="TemperatureDifference"><Real quantity="ThermodynamicTemperature" unit="K" relativeQuantity="true"/></SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logStatusDiscard" description="discarded steps"/>
    <Category name="logStatusError" description="errors"/>
    <Category name="logEvents" description="learning memory loaded and written"/>
    <Category name="logFMICalls" description="trace of the FMI calls"/>
    <Category name="logAll" description="everything"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1200.0" stepSize="1.0"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="Tsec_evap_out" valueReference="1" description="measured outlet temperature of the evaporator secondary flux" causality="input" variability="discrete">
      <Real declaredType="Temperature" unit="degC" start="-22.18"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="TSH" valueReference="2" description="measured superheat at the evaporator outlet" causality="input" variability="discrete">
      <Real declaredType="TemperatureDifference" unit="K" start="14.65"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="Tsec_evap_out_ref" valueReference="3" description="reference of Tsec_evap_out" causality="input" variability="discrete">
      <Real declaredType="Temperature" unit="degC" start="-22.18"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="TSH_ref" valueReference="4" description="reference of TSH" causality="input" variability="discrete">
      <Real declaredType="TemperatureDifference" unit="K" start="14.65"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="Av" valueReference="5" description="valve opening command Av = Av_nominal + Av_fb + Av_ff, within [10, 100]" causality="output" variability="discrete">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="N" valueReference="6" description="compressor speed command N = N_nominal + N_fb + N_ff, within [30, 50]" causality="output" variability="discrete">
      <Real unit="Hz"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="Av_fb" valueReference="7" description="feedback part u_C of Av (applied share, deviation from nominal)" causality="output" variability="discrete">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="N_fb" valueReference="8" description="feedback part u_C of N (applied share, deviation from nominal)" causality="output" variability="discrete">
      <Real unit="Hz"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="Av_ff" valueReference="9" description="learned feedforward u_F of Av (deviation from nominal)" causality="output" variability="discrete">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="N_ff" valueReference="10" description="learned feedforward u_F of N (deviation from nominal)" causality="output" variability="discrete">
      <Real unit="Hz"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="iteration" valueReference="1" description="trial being run (1 for the first; completed trials in memory_file + 1)" causality="output" variability="discrete">
      <Integer/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="controller" valueReference="2" description="feedback controller: 1 = C1 (decentralized PID), 2 = C2 (multivariable PID), 3 = PI* (decentralized PI)" causality="parameter" variability="fixed">
      <Integer min="1" max="3" start="1"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="lffc" valueReference="3" description="learning feedforward: 0 = none, 1 = B-spline network, 2 = zero-phase low-pass, 3 = quadratic norm-optimal ILC, 4 = index-optimal ILC (minimises the benchmark's J against the first trial on the standard scenario's timing, trial_length >= 1200 s; C6 with controller = 1), both through the closed-loop model of model_file" causality="parameter" variability="fixed">
      <Integer min="0" max="4" start="0"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="gamma" valueReference="11" description="learning gain (both channels)" causality="parameter" variability="fixed">
      <Real min="0" start="0.1"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="tau" valueReference="12" description="time constant of the zero-phase low-pass (lffc = 2); 0 = no filtering" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="0.0"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="bsn_m" valueReference="4" description="B-spline half support in samples: support d = 2 bsn_m Ts (lffc = 1)" causality="parameter" variability="fixed">
      <Integer min="1" start="9"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="bsn_dilation" valueReference="5" description="B-spline dilation: nodes every d / bsn_dilation (2: half overlap)" causality="parameter" variability="fixed">
      <Integer min="2" start="2"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="Ts" valueReference="13" description="sample time of the controller" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="1.0"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="trial_length" valueReference="14" description="length of one learning trial (a multiple of Ts); a trial is complete when the last sample before startTime + trial_length is taken" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="1200.0"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="memory_file" valueReference="1" description="file holding the learned feedforward between trials; empty = no memory" causality="parameter" variability="fixed">
      <String start=""/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="learn" valueReference="1" description="update memory_file at fmi2Terminate after a completed trial" causality="parameter" variability="fixed">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="Av_nominal" valueReference="15" description="nominal valve opening (bumpless start value)" causality="parameter" variability="fixed">
      <Real unit="%" start="48.79"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="N_nominal" valueReference="16" description="nominal compressor speed (bumpless start value)" causality="parameter" variability="fixed">
      <Real unit="Hz" start="36.45"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="C1_Tsec_Kp" valueReference="17" description="C1 loop Tsec_evap_out: proportional gain" causality="parameter" variability="tunable">
      <Real unit="Hz/K" start="-10.933420391417087"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="C1_Tsec_Ti" valueReference="18" description="C1 loop Tsec_evap_out: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="20.17"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="C1_Tsec_Td" valueReference="19" description="C1 loop Tsec_evap_out: derivative time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="0"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="C1_Tsec_N" valueReference="20" description="C1 loop Tsec_evap_out: derivative filter factor (filter time Td/N)" causality="parameter" variability="tunable">
      <Real min="0" start="10.0"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="C1_Tsec_b" valueReference="21" description="C1 loop Tsec_evap_out: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="C1_Tsec_c" valueReference="22" description="C1 loop Tsec_evap_out: derivative set-point weight" causality="parameter" variability="tunable">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="C1_TSH_Kp" valueReference="23" description="C1 loop TSH: proportional gain" causality="parameter" variability="tunable">
      <Real unit="%/K" start="-0.26011861408802417"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="C1_TSH_Ti" valueReference="24" description="C1 loop TSH: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="9.923"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="C1_TSH_Td" valueReference="25" description="C1 loop TSH: derivative time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="0"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="C1_TSH_N" valueReference="26" description="C1 loop TSH: derivative filter factor (filter time Td/N)" causality="parameter" variability="tunable">
      <Real min="0" start="10.0"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="C1_TSH_b" valueReference="27" description="C1 loop TSH: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="C1_TSH_c" valueReference="28" description="C1 loop TSH: derivative set-point weight" causality="parameter" variability="tunable">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="C2_Tsec_Kp" valueReference="29" description="C2 decoupled loop Tsec_evap_out: proportional gain" causality="parameter" variability="tunable">
      <Real unit="1" start="0.2731581798483207"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="C2_Tsec_Ti" valueReference="30" description="C2 decoupled loop Tsec_evap_out: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="20.17"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="C2_Tsec_Td" valueReference="31" description="C2 decoupled loop Tsec_evap_out: derivative time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="0"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="C2_Tsec_N" valueReference="32" description="C2 decoupled loop Tsec_evap_out: derivative filter factor (filter time Td/N)" causality="parameter" variability="tunable">
      <Real min="0" start="10.0"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="C2_Tsec_b" valueReference="33" description="C2 decoupled loop Tsec_evap_out: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="C2_Tsec_c" valueReference="34" description="C2 decoupled loop Tsec_evap_out: derivative set-point weight" causality="parameter" variability="tunable">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="C2_TSH_Kp" valueReference="35" description="C2 decoupled loop TSH: proportional gain" causality="parameter" variability="tunable">
      <Real unit="1" start="0.2719090930793287"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="C2_TSH_Ti" valueReference="36" description="C2 decoupled loop TSH: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="1.139"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="C2_TSH_Td" valueReference="37" description="C2 decoupled loop TSH: derivative time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="0"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="C2_TSH_N" valueReference="38" description="C2 decoupled loop TSH: derivative filter factor (filter time Td/N)" causality="parameter" variability="tunable">
      <Real min="0" start="10.0"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="C2_TSH_b" valueReference="39" description="C2 decoupled loop TSH: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="C2_TSH_c" valueReference="40" description="C2 decoupled loop TSH: derivative set-point weight" causality="parameter" variability="tunable">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 48 -->
    <ScalarVariable name="PIstar_Tsec_Kp" valueReference="41" description="PI* loop Tsec_evap_out: proportional gain" causality="parameter" variability="tunable">
      <Real unit="Hz/K" start="-15.08522262030711"/>
    </ScalarVariable>
    <!-- 49 -->
    <ScalarVariable name="PIstar_Tsec_Ti" valueReference="42" description="PI* loop Tsec_evap_out: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="12.866836427444774"/>
    </ScalarVariable>
    <!-- 50 -->
    <ScalarVariable name="PIstar_Tsec_b" valueReference="43" description="PI* loop Tsec_evap_out: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 51 -->
    <ScalarVariable name="PIstar_TSH_Kp" valueReference="44" description="PI* loop TSH: proportional gain" causality="parameter" variability="tunable">
      <Real unit="%/K" start="-1.2183331548768823"/>
    </ScalarVariable>
    <!-- 52 -->
    <ScalarVariable name="PIstar_TSH_Ti" valueReference="45" description="PI* loop TSH: integral time" causality="parameter" variability="tunable">
      <Real unit="s" min="0" start="3.072103568753986"/>
    </ScalarVariable>
    <!-- 53 -->
    <ScalarVariable name="PIstar_TSH_b" valueReference="46" description="PI* loop TSH: proportional set-point weight" causality="parameter" variability="tunable">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 54 -->
    <ScalarVariable name="C2_D_Av_Tsec" valueReference="47" description="C2 static decoupler (inverse steady-state gain): Av per unit of the Tsec loop output" causality="parameter" variability="fixed">
      <Real unit="%/K" start="-23.29253879961411"/>
    </ScalarVariable>
    <!-- 55 -->
    <ScalarVariable name="C2_D_Av_TSH" valueReference="48" description="C2 static decoupler (inverse steady-state gain): Av per unit of the TSH loop output" causality="parameter" variability="fixed">
      <Real unit="%/K" start="-0.3354698224110141"/>
    </ScalarVariable>
    <!-- 56 -->
    <ScalarVariable name="C2_D_N_Tsec" valueReference="49" description="C2 static decoupler (inverse steady-state gain): N per unit of the Tsec loop output" causality="parameter" variability="fixed">
      <Real unit="Hz/K" start="-50.95938775394746"/>
    </ScalarVariable>
    <!-- 57 -->
    <ScalarVariable name="C2_D_N_TSH" valueReference="50" description="C2 static decoupler (inverse steady-state gain): N per unit of the TSH loop output" causality="parameter" variability="fixed">
      <Real unit="Hz/K" start="1.5424082715246403"/>
    </ScalarVariable>
    <!-- 58 -->
    <ScalarVariable name="gamma_Av_factor" valueReference="51" description="per-channel factor on gamma for the valve channel (learning gain of Av = gamma * gamma_Av_factor)" causality="parameter" variability="fixed">
      <Real min="0" start="1.0"/>
    </ScalarVariable>
    <!-- 59 -->
    <ScalarVariable name="gamma_N_factor" valueReference="52" description="per-channel factor on gamma for the compressor channel (learning gain of N = gamma * gamma_N_factor)" causality="parameter" variability="fixed">
      <Real min="0" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="q_tau" valueReference="53" description="Q-filter of the learning update (an addition to the paper): u_F = Q[u_F + gamma H(u_C)], Q the zero-phase first-order low-pass of this time constant; 0 = none" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="forgetting" valueReference="54" description="forgetting factor phi of the learning update (an addition to the paper): u_F = Q[(1 - phi) u_F + gamma H(u_C)]; 0 = none" causality="parameter" variability="fixed">
      <Real min="0" max="0.999" start="0.0"/>
    </ScalarVariable>
    <!-- 62 -->
    <ScalarVariable name="model_file" valueReference="2" description="closed-loop model (JSON, format pid2018-closed-loop-model version 2) the norm-optimal updates (lffc = 3, 4) learn through; empty = the model in this FMU's resources (C1 around the nominal plant)" causality="parameter" variability="fixed">
      <String start=""/>
    </ScalarVariable>
    <!-- 63 -->
    <ScalarVariable name="ilc_q_Tsec" valueReference="55" description="norm-optimal ILC (lffc = 3): weight of the Tsec_evap_out tracking error" causality="parameter" variability="fixed">
      <Real unit="1/K2" min="0" start="1.0"/>
    </ScalarVariable>
    <!-- 64 -->
    <ScalarVariable name="ilc_q_TSH" valueReference="56" description="norm-optimal ILC (lffc = 3): weight of the TSH tracking error" causality="parameter" variability="fixed">
      <Real unit="1/K2" min="0" start="0.1"/>
    </ScalarVariable>
    <!-- 65 -->
    <ScalarVariable name="ilc_r_Av" valueReference="57" description="norm-optimal ILC (lffc = 3): weight of the trial-to-trial change of the Av feedforward (sets the learning speed; > 0)" causality="parameter" variability="fixed">
      <Real unit="1/%2" min="0" start="1e-5"/>
    </ScalarVariable>
    <!-- 66 -->
    <ScalarVariable name="ilc_r_N" valueReference="58" description="norm-optimal ILC (lffc = 3): weight of the trial-to-trial change of the N feedforward (sets the learning speed; > 0)" causality="parameter" variability="fixed">
      <Real unit="1/Hz2" min="0" start="1e-4"/>
    </ScalarVariable>
    <!-- 67 -->
    <ScalarVariable name="ilc_s_Av" valueReference="59" description="norm-optimal ILC (lffc = 3): weight of the sample-to-sample variation of the Av feedforward (smoothness, input variation)" causality="parameter" variability="fixed">
      <Real unit="1/%2" min="0" start="1.0"/>
    </ScalarVariable>
    <!-- 68 -->
    <ScalarVariable name="ilc_s_N" valueReference="60" description="norm-optimal ILC (lffc = 3): weight of the sample-to-sample variation of the N feedforward (smoothness, input variation)" causality="parameter" variability="fixed">
      <Real unit="1/Hz2" min="0" start="0.3"/>
    </ScalarVariable>
    <!-- 69 -->
    <ScalarVariable name="ilc_prox" valueReference="61" description="index-optimal ILC (lffc = 4): weight of the trial-to-trial change of both feedforwards, in units of J per %2 (Av) and per Hz2 (N); sets the learning speed; > 0; part of the learning setup, so a memory learned with another value is refused" causality="parameter" variability="fixed">
      <Real min="1e-12" start="1e-6"/>
    </ScalarVariable>
    <!-- 70 -->
    <ScalarVariable name="ilc_index_q_Tsec" valueReference="62" description="index-optimal ILC (lffc = 4): weight q of the squared Tsec_evap_out error the law adds to J (it minimises J + q/2 sum e1^2 over the trial), in units of J per K2 and sample; >= 0, 0 = J alone; part of the learning setup" causality="parameter" variability="fixed">
      <Real unit="1/K2" min="0" start="0.3"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1 2 3 4"/>
      <Unknown index="6" dependencies="1 2 3 4"/>
      <Unknown index="7" dependencies="1 2 3 4"/>
      <Unknown index="8" dependencies="1 2 3 4"/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
