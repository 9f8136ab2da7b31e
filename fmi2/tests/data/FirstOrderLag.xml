<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="FirstOrderLag"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="First-order lag dy/dt = (k*u - y)/T, stepped with its exact solution (fmi2 crate test model)"
  generationTool="fmi2 crate"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="FirstOrderLag"
    canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Model events"/>
    <Category name="logStatusWarning" description="Warnings"/>
    <Category name="logStatusDiscard" description="Discarded steps"/>
    <Category name="logStatusError" description="Errors"/>
    <Category name="logFMICalls" description="Trace of FMI calls"/>
    <Category name="logAll" description="Everything"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.1"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous" description="Input">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="tunable" description="Static gain">
      <Real start="2"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="T" valueReference="3" causality="parameter" variability="tunable" description="Time constant">
      <Real unit="s" start="0.5" min="1e-9"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="exact" description="Output (the state)">
      <Real start="0"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="y_limit" valueReference="5" causality="parameter" variability="tunable" description="A step whose result exceeds |y_limit| is discarded">
      <Real start="1000000"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="steps" valueReference="0" causality="local" variability="discrete" description="Completed steps">
      <Integer/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="fault_injection" valueReference="1" causality="parameter" variability="tunable" description="Steps from fault_time on: 1 panic, 2 NaN output, 3 fmi2Warning, 4 fmi2Discard, 5 fmi2Error, 6 fmi2Fatal (tests of the runtime and of masters)">
      <Integer start="0"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="hold" valueReference="0" causality="parameter" variability="tunable" description="Freeze y while true">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed" description="Text echoed in the initialization log message">
      <String start="lag"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="fault_time" valueReference="6" causality="parameter" variability="tunable" description="fault_injection acts on steps starting at or after this time">
      <Real unit="s" start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
