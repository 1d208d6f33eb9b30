<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T05:33:38.269661+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="highway.nod.xml"/>
        <edge-files value="highway.edg.xml"/>
    </input>

    <output>
        <output-file value="highway.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,1000.00,0.00" origBoundary="0.00,0.00,1000.00,0.00" projParameter="!"/>

    <edge id="hw" from="west" to="east" priority="-1" spreadType="center">
        <lane id="hw_0" index="0" speed="36.11" length="1000.00" width="3.50" shape="0.00,-3.50 1000.00,-3.50"/>
        <lane id="hw_1" index="1" speed="36.11" length="1000.00" width="3.50" shape="0.00,0.00 1000.00,0.00"/>
        <lane id="hw_2" index="2" speed="36.11" length="1000.00" width="3.50" shape="0.00,3.50 1000.00,3.50"/>
    </edge>

    <junction id="east" type="dead_end" x="1000.00" y="0.00" incLanes="hw_0 hw_1 hw_2" intLanes="" shape="1000.00,-5.25 1000.00,5.25"/>
    <junction id="west" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,5.25 0.00,-5.25"/>

</net>
