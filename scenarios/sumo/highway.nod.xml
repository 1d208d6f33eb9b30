<?xml version="1.0" encoding="UTF-8"?>
<!-- A straight 1 km highway along +x (vlpnet's scenarios/highway.toml street lights cover it). -->
<nodes>
    <node id="west" x="0.0" y="0.0"/>
    <node id="east" x="1000.0" y="0.0"/>
</nodes>
