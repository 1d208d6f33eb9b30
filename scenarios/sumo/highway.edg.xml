<?xml version="1.0" encoding="UTF-8"?>
<!-- Three 3.5 m lanes centred on y = 0 (lane centres y = -3.5, 0, 3.5), 130 km/h. -->
<edges>
    <edge id="hw" from="west" to="east" numLanes="3" speed="36.11" width="3.5" spreadType="center"/>
</edges>
