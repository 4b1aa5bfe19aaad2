<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="emotor_cooling" guid="{7a6e8a2c-5d79-5964-91ea-c97df4999e13}" description="SPH heat transfer (2D, 3 phases) from the case emotor_cooling; platforms linux64 (x86-64 Linux, glibc) and win64 (x86-64 Windows 10 or later): binaries/ holds those built when the FMU was packed" generationTool="sph-thermal 0.1.0" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="sph_thermal" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="K">
      <BaseUnit K="1"/>
    </Unit>
    <Unit name="W">
      <BaseUnit kg="1" m="2" s="-3"/>
    </Unit>
    <Unit name="J">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="W/m2">
      <BaseUnit kg="1" s="-3"/>
    </Unit>
    <Unit name="W/(m2.K)">
      <BaseUnit kg="1" s="-3" K="-1"/>
    </Unit>
    <Unit name="J/(kg.K)">
      <BaseUnit m="2" s="-2" K="-1"/>
    </Unit>
    <Unit name="W/(m.K)">
      <BaseUnit kg="1" m="1" s="-3" K="-1"/>
    </Unit>
    <Unit name="W/K">
      <BaseUnit kg="1" m="2" s="-3" K="-1"/>
    </Unit>
    <Unit name="rpm">
      <BaseUnit s="-1" rad="1" factor="0.10471975511965977"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="kg/s">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusError" description="Messages with status fmi2Error (always logged)"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal (always logged)"/>
    <Category name="logCalls" description="Every FMI function call"/>
    <Category name="logSolver" description="Solver set-up and substeps"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1800.0" stepSize="10.0"/>
  <ModelVariables>
    <ScalarVariable name="oil.T_mean" valueReference="0" description="Mass-weighted mean temperature of fluid oil" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="oil.T_min" valueReference="1" description="Lowest particle temperature of fluid oil" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="oil.T_max" valueReference="2" description="Highest particle temperature of fluid oil" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="housing.T" valueReference="3" description="Prescribed temperature of wall housing" causality="input" variability="continuous">
      <Real unit="K" min="0.0" max="100000.0" start="320.0"/>
    </ScalarVariable>
    <ScalarVariable name="housing.Q" valueReference="4" description="Heat flow from wall housing into its surroundings, averaged over the last communication step" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <ScalarVariable name="housing.E" valueReference="5" description="Energy that has left wall housing since the start" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/>
    </ScalarVariable>
    <ScalarVariable name="housing.q" valueReference="6" description="Mean heat flux Q / A over the wetted area of wall housing" causality="output" variability="continuous" initial="calculated">
      <Real unit="W/m2"/>
    </ScalarVariable>
    <ScalarVariable name="housing.htc" valueReference="7" description="Heat transfer coefficient q / (T_surface - T_ref) of wall housing" causality="output" variability="continuous" initial="calculated">
      <Real unit="W/(m2.K)"/>
    </ScalarVariable>
    <ScalarVariable name="housing.T_ref" valueReference="8" description="Near-wall reference temperature of the surroundings of wall housing" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.T" valueReference="9" description="Mean temperature of wall winding" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.Q" valueReference="10" description="Heat flow from wall winding into its surroundings, averaged over the last communication step" causality="output" variability="continuous" initial="calculated">
      <Real unit="W"/>
    </ScalarVariable>
    <ScalarVariable name="winding.E" valueReference="11" description="Energy that has left wall winding since the start" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/>
    </ScalarVariable>
    <ScalarVariable name="winding.q" valueReference="12" description="Mean heat flux Q / A over the wetted area of wall winding" causality="output" variability="continuous" initial="calculated">
      <Real unit="W/m2"/>
    </ScalarVariable>
    <ScalarVariable name="winding.htc" valueReference="13" description="Heat transfer coefficient q / (T_surface - T_ref) of wall winding" causality="output" variability="continuous" initial="calculated">
      <Real unit="W/(m2.K)"/>
    </ScalarVariable>
    <ScalarVariable name="winding.T_ref" valueReference="14" description="Near-wall reference temperature of the surroundings of wall winding" causality="output" variability="continuous" initial="calculated">
      <Real unit="K" min="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.Q_in" valueReference="15" description="Heat generated inside wall winding, spread over its particles" causality="input" variability="continuous">
      <Real unit="W" min="-1000000000000.0" max="1000000000000.0" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="stored_energy" valueReference="16" description="Heat stored in the evolving particles, sum of m cp T over fluids and evolving walls" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/>
    </ScalarVariable>
    <ScalarVariable name="oil.temp_0" valueReference="17" description="Initial temperature of phase oil" causality="parameter" variability="fixed" initial="exact">
      <Real unit="K" min="0.0" max="100000.0" start="330.0"/>
    </ScalarVariable>
    <ScalarVariable name="oil.heat_cap" valueReference="18" description="Specific heat capacity of phase oil" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/(kg.K)" min="0.01" max="1000000.0" start="2000.0"/>
    </ScalarVariable>
    <ScalarVariable name="oil.heat_cond" valueReference="19" description="Thermal conductivity of phase oil" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m.K)" min="1e-6" max="1000000000.0" start="0.13"/>
    </ScalarVariable>
    <ScalarVariable name="housing.temp_0" valueReference="20" description="Initial temperature of phase housing" causality="parameter" variability="fixed" initial="exact">
      <Real unit="K" min="0.0" max="100000.0" start="320.0"/>
    </ScalarVariable>
    <ScalarVariable name="housing.heat_cap" valueReference="21" description="Specific heat capacity of phase housing" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/(kg.K)" min="0.01" max="1000000.0" start="470.0"/>
    </ScalarVariable>
    <ScalarVariable name="housing.heat_cond" valueReference="22" description="Thermal conductivity of phase housing" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m.K)" min="1e-6" max="1000000000.0" start="45.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.temp_0" valueReference="23" description="Initial temperature of phase winding" causality="parameter" variability="fixed" initial="exact">
      <Real unit="K" min="0.0" max="100000.0" start="340.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.heat_cap" valueReference="24" description="Specific heat capacity of phase winding" causality="parameter" variability="fixed" initial="exact">
      <Real unit="J/(kg.K)" min="0.01" max="1000000.0" start="385.0"/>
    </ScalarVariable>
    <ScalarVariable name="winding.heat_cond" valueReference="25" description="Thermal conductivity of phase winding" causality="parameter" variability="fixed" initial="exact">
      <Real unit="W/(m.K)" min="1e-6" max="1000000000.0" start="400.0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="17" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="17"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
