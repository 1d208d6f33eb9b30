<?xml version="1.0" encoding="UTF-8"?>
<!-- 40 vehicles (34 cars, 6 trucks) entering over 20 s; vType ids and lengths match the vehicle
     types of scenarios/highway.toml (the FCD importer takes the length from the scenario). -->
<routes>
    <vType id="car" length="4.5" width="1.8" height="1.5" maxSpeed="36.0" speedFactor="normc(0.8,0.1,0.6,1.0)"
           lcStrategic="1.0" lcSpeedGain="1.0" sigma="0.5"/>
    <vType id="truck" vClass="truck" length="12.0" width="2.5" height="3.8" maxSpeed="25.0" sigma="0.5"/>
    <route id="through" edges="hw"/>
    <flow id="cars" type="car" route="through" begin="0" end="20" number="34" departLane="random"
          departSpeed="max" departPos="base"/>
    <flow id="trucks" type="truck" route="through" begin="1" end="19" number="6" departLane="0"
          departSpeed="max" departPos="base"/>
</routes>
