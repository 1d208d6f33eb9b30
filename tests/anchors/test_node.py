"""Anchor beacons: one per anchor, in emitter order, announced periodically."""

import asyncio

from anchors.node import beacon_loop, beacons_of
from coordinator.scenario.shipped import DEFAULT_SCENARIO
from coordinator.scenario.model import load_scenario


def test_beacons_of_lists_every_anchor_with_its_geometry():
    net = load_scenario(DEFAULT_SCENARIO).network()
    beacons = beacons_of(net)
    assert [b.anchor_id for b in beacons] == ["L1", "L2", "L3", "L4"]
    assert beacons[1].position == [1.0, 9.0, 5.0] and beacons[1].normal == [0.0, 0.0, -1.0]


async def test_beacon_loop_repeats_until_cancelled():
    beacon = beacons_of(load_scenario(DEFAULT_SCENARIO).network())[0]
    sent = []
    task = asyncio.ensure_future(beacon_loop(beacon, sent.append, period_s=0.01))
    await asyncio.sleep(0.055)
    task.cancel()
    assert len(sent) >= 2 and all(b is beacon for b in sent)
