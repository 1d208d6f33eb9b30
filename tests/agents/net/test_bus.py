"""The Bus implementations: key matching, in-memory delivery and liveliness, and Zenoh over loopback."""

import asyncio

import pytest

from agents.net.bus import MemoryHub, ZenohBus, key_matches, zenoh_config
from coordinator.distributed.launch import free_loopback_endpoint


@pytest.mark.parametrize("expr, key, ok", [
    ("a/*/c", "a/b/c", True), ("a/*", "a/b/c", False), ("a/**", "a/b/c", True), ("a/**/c", "a/c", True),
    ("a/b", "a/b", True), ("a/b", "a/c", False), ("vlpnet/r1/est/*", "vlpnet/r2/est/V1", False),
])
def test_key_matches_follows_zenoh_wildcards(expr, key, ok):
    assert key_matches(expr, key) is ok


async def test_memory_bus_delivers_to_matching_subscribers_only():
    hub = MemoryHub()
    a, b = hub.bus(), hub.bus()
    got = []
    unsubscribe = b.subscribe("x/*", lambda k, p: got.append((k, p)))
    b.subscribe("y/*", lambda k, p: got.append(("wrong", p)))
    a.publish("x/1", b"one")
    await asyncio.sleep(0)
    unsubscribe()
    a.publish("x/2", b"two")
    await asyncio.sleep(0)
    assert got == [("x/1", b"one")]


async def test_memory_bus_tokens_are_seen_with_history_and_on_close():
    hub = MemoryHub()
    a, b = hub.bus(), hub.bus()
    a.declare_token("alive/agent/V1")
    seen = []
    b.watch("alive/agent/*", lambda k, alive: seen.append((k, alive)))
    await asyncio.sleep(0)
    await a.aclose()
    await asyncio.sleep(0)
    assert seen == [("alive/agent/V1", True), ("alive/agent/V1", False)]


async def test_zenoh_bus_router_and_clients_deliver_and_report_liveliness():
    ep = free_loopback_endpoint()
    hub = ZenohBus(zenoh_config(mode="router", listen=[ep]))
    a = ZenohBus(zenoh_config(mode="client", connect=[ep]))
    b = ZenohBus(zenoh_config(mode="client", connect=[ep]))
    try:
        got, seen = asyncio.Queue(), asyncio.Queue()
        b.subscribe("t/est/*", lambda k, p: got.put_nowait((k, p)))
        hub.watch("t/alive/*", lambda k, alive: seen.put_nowait((k, alive)))
        undeclare = a.declare_token("t/alive/a")
        assert await asyncio.wait_for(seen.get(), 10) == ("t/alive/a", True)
        async with asyncio.timeout(30):  # b's subscription reaches the router some time after declare
            while got.empty():
                a.publish("t/est/probe", b"?")
                await asyncio.sleep(0.05)
        await asyncio.sleep(0.2)
        while not got.empty():
            got.get_nowait()
        for i in range(300):  # more than the 256-deep FIFO that deadlocks a blocking handler
            a.publish("t/est/a", bytes([i % 256]))
        items = [await asyncio.wait_for(got.get(), 10) for _ in range(300)]
        assert [p[0] for _, p in items] == [i % 256 for i in range(300)]
        undeclare()
        assert await asyncio.wait_for(seen.get(), 10) == ("t/alive/a", False)
    finally:
        for bus in (b, a, hub):
            await bus.aclose()


async def test_zenoh_critical_messages_reach_a_slow_subscriber_through_a_flood_that_drops_regular_ones():
    """Why the playback's epoch inputs are critical: on a link congested by regular traffic Zenoh
    drops regular messages (the default congestion control), inputs included; critical ones go in
    their own priority queue and block instead of being dropped."""
    import time

    import zenoh

    ep = free_loopback_endpoint()
    hub = ZenohBus(zenoh_config(mode="router", listen=[ep]))
    sender = ZenohBus(zenoh_config(mode="client", connect=[ep]))
    slow = zenoh.open(zenoh_config(mode="client", connect=[ep]))
    got = {"t/flood": 0, "t/input": 0}

    def on_sample(sample) -> None:  # a receiver that cannot keep up: 0.5 ms per message
        time.sleep(0.0005)
        got[str(sample.key_expr)] += 1

    sub = slow.declare_subscriber("t/*", zenoh.handlers.Callback(on_sample, indirect=False))
    try:
        async with asyncio.timeout(30):  # the subscription reaches the router some time after declare
            while not got["t/input"]:
                sender.publish("t/input", b"?", critical=True)
                await asyncio.sleep(0.05)
        got["t/input"] = 0
        for i in range(20_000):
            sender.publish("t/flood", bytes(2000))
            if i % 200 == 0:
                sender.publish("t/input", b"epoch", critical=True)
        async with asyncio.timeout(60):
            while got["t/input"] < 100:
                await asyncio.sleep(0.05)
        assert got["t/input"] == 100
        assert got["t/flood"] < 20_000  # the link was congested: regular messages were dropped
    finally:
        sub.undeclare()
        slow.close()
        for bus in (sender, hub):
            await bus.aclose()


async def test_a_failing_handler_does_not_keep_the_sample_from_the_other_buses_of_its_session():
    from agents.net.bus import ZenohSession

    session = ZenohSession(zenoh_config(mode="router", listen=[free_loopback_endpoint()]))
    loop = asyncio.get_running_loop()
    errors, got = [], asyncio.Event()
    loop.set_exception_handler(lambda _loop, context: errors.append(context["exception"]))
    try:
        a, b = session.bus(), session.bus()

        def fails(key, payload):
            raise RuntimeError("handler of bus a")

        a.subscribe("t/x", fails)
        b.subscribe("t/x", lambda key, payload: got.set())
        a.publish("t/x", b"sample")
        await asyncio.wait_for(got.wait(), 10.0)
        assert [str(e) for e in errors] == ["handler of bus a"]
    finally:
        loop.set_exception_handler(None)
        session.close()
