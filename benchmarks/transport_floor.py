"""The transport's own floor for a distributed run: bare Zenoh puts and callbacks, nothing else.

The same topology as agents as tasks (``coordinator.distributed``): a router session for the
coordinator, one client session shared by N buses, each bus subscribed to the estimate keys of the
units it hears (the scenario's links) and the router subscribed to every estimate. A round is
every bus publishing one estimate-sized payload and every subscriber receiving it; no decoding, no
computing, no barrier. The runtime's round over this floor is what the runtime itself costs.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import numpy as np

__all__ = ["measure_floor"]


def measure_floor(scenario: Any, rounds: int) -> dict[str, Any]:
    """Median round (ms) and mean put (us) of the bare loop over the scenario's subscriptions."""
    return asyncio.run(_floor(scenario, rounds))


async def _floor(scenario: Any, rounds: int) -> dict[str, Any]:
    from agents.net.bus import ZenohBus, ZenohSession, zenoh_config
    from agents.net.wire import encode_est
    from coordinator.distributed.launch import free_loopback_endpoint

    net = scenario.network()
    units = list(net.unit_ids)
    heard = [sorted({int(t) for r, t in zip(net.link_rx_unit, net.link_tx_unit) if r == j and t >= 0})
             for j in range(len(units))]
    endpoint = free_loopback_endpoint()
    hub = ZenohBus(zenoh_config(mode="router", listen=[endpoint]))
    session = ZenohSession(zenoh_config(mode="client", connect=[endpoint]))
    buses = [session.bus() for _ in units]
    payload = encode_est(units[-1], 999, 999, [1.5, 2.5, 1.0], prev=[1.5, 2.5, 1.0], lam=[0.25])
    expected = sum(len(h) for h in heard) + len(units)
    received = [0]
    complete = asyncio.Event()

    def on_sample(key: str, data: bytes) -> None:
        received[0] += 1
        if received[0] >= expected:
            complete.set()

    for bus, h in zip(buses, heard):
        for i in h:
            bus.subscribe(f"floor/est/{units[i]}", on_sample)
    hub.subscribe("floor/est/*", on_sample)
    await _wait_until_routed(buses[0], hub, session)
    times, put_s = [], 0.0
    try:
        for _ in range(rounds):
            received[0] = 0
            complete.clear()
            start = time.perf_counter()
            for bus, unit in zip(buses, units):
                t = time.perf_counter()
                bus.publish(f"floor/est/{unit}", payload)
                put_s += time.perf_counter() - t
            await asyncio.wait_for(complete.wait(), 30.0)
            times.append(time.perf_counter() - start)
    finally:
        for bus in buses:
            await bus.aclose()
        session.close()
        await hub.aclose()
    return {"round_median_ms": float(np.median(times) * 1e3), "put_us": put_s / (rounds * len(units)) * 1e6,
            "deliveries_per_round": expected}


async def _wait_until_routed(bus: Any, hub: Any, session: Any) -> None:
    """Until a probe published on the shared session reaches the router: the subscriptions are
    declared there and the loop measures steady state, not session start-up."""
    arrived = asyncio.Event()
    hub.subscribe("floor/probe", lambda key, data: arrived.set())
    deadline = time.monotonic() + 30.0
    while not arrived.is_set():
        bus.publish("floor/probe", b"probe")
        try:
            await asyncio.wait_for(arrived.wait(), 0.1)
        except TimeoutError:
            if time.monotonic() > deadline:
                raise
