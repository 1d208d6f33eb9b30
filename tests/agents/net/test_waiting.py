"""The wait helper (agents/net/waiting.py): woken by notify, bounded by its timeout, never polling."""

import asyncio

import pytest

from agents.net.waiting import Changes


async def test_wait_for_wakes_on_notify_once_the_predicate_holds():
    changes, state = Changes(), {"n": 0}
    waiter = asyncio.create_task(changes.wait_for(lambda: state["n"] >= 2, timeout_s=5.0))
    for _ in range(2):
        await asyncio.sleep(0)  # let the waiter test the predicate and sleep
        assert not waiter.done()
        state["n"] += 1
        changes.notify()
    await asyncio.wait_for(waiter, 1.0)
    assert state["n"] == 2


async def test_wait_for_tests_the_predicate_only_when_notified():
    """No polling: a change nobody notified goes unseen, however long the loop runs."""
    changes, state, calls = Changes(), {"ready": False}, []

    def ready():
        calls.append(1)
        return state["ready"]

    waiter = asyncio.create_task(changes.wait_for(ready))
    await asyncio.sleep(0)
    state["ready"] = True  # changed, but not notified
    await asyncio.sleep(0.02)  # the point of this test: time passes and nothing happens
    assert not waiter.done() and len(calls) == 1
    changes.notify()
    await asyncio.wait_for(waiter, 1.0)
    assert len(calls) == 2


async def test_every_waiter_wakes_on_one_notify():
    changes, state = Changes(), {"ready": False}
    waiters = [asyncio.create_task(changes.wait_for(lambda: state["ready"])) for _ in range(3)]
    await asyncio.sleep(0)
    state["ready"] = True
    changes.notify()
    await asyncio.wait_for(asyncio.gather(*waiters), 1.0)


async def test_wait_for_times_out():
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    waiter = asyncio.create_task(Changes().wait_for(lambda: False, timeout_s=0.05))
    await asyncio.wait([waiter], timeout=2.0)
    assert waiter.done() and isinstance(waiter.exception(), TimeoutError)
    assert loop.time() - t0 >= 0.05


async def test_wait_for_returns_at_once_when_the_predicate_already_holds():
    calls = []

    def ready():
        calls.append(1)
        return True

    coro = Changes().wait_for(ready, timeout_s=0.0)
    with pytest.raises(StopIteration):  # finished on its first step: it never yielded to the loop
        coro.send(None)
    assert calls == [1]


async def test_cancelling_a_waiter_is_not_a_timeout():
    changes = Changes()
    waiter = asyncio.create_task(changes.wait_for(lambda: False, timeout_s=5.0))
    await asyncio.sleep(0)
    waiter.cancel()
    with pytest.raises(asyncio.CancelledError):
        await waiter
