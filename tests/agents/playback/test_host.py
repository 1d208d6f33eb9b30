"""The agents a process hosts live in one task group: a vehicle whose agent fails or is cancelled
from outside is reported and the others keep running; a stopped vehicle is not a failure."""

import asyncio

import pytest

import agents.playback.host as host_module
from agents.net.bus import MemoryHub
from agents.playback.host import AgentHost
from agents.playback.tracker import TrackerOptions


class ScriptedAgent:
    """Stands in for a PlaybackAgent: vehicle 1 fails, vehicle 2 returns, the others wait."""

    started: dict[int, asyncio.Event] = {}

    def __init__(self, bus, run_id, index, n_vehicles, options):
        self.index, self.counters = index, {"sent": 1, "received": 0, "invalid": 0, "send_failed": 0}

    async def run(self):
        ScriptedAgent.started[self.index].set()
        if self.index == 1:
            raise RuntimeError("tracker failed")
        if self.index == 2:
            return
        await asyncio.Event().wait()


@pytest.fixture
def host(monkeypatch):
    monkeypatch.setattr(host_module, "PlaybackAgent", ScriptedAgent)
    ended: list[tuple[int, str | None]] = []
    changed = asyncio.Event()

    def on_ended(index, error):
        ended.append((index, None if error is None else str(error)))
        changed.set()

    ScriptedAgent.started = {j: asyncio.Event() for j in range(5)}
    h = AgentHost(MemoryHub().bus, "run", 5, TrackerOptions(), on_ended=on_ended)
    return h, ended, changed


async def test_a_failed_agent_is_reported_and_the_others_keep_running(host):
    h, ended, changed = host
    await h.open()
    for j in (0, 1, 3):
        h.start(j)
    await changed.wait()
    await ScriptedAgent.started[0].wait()
    assert ended == [(1, "tracker failed")]
    assert not h.tasks[0].done() and not h.tasks[3].done()
    await h.aclose()
    assert ended == [(1, "tracker failed")] and h.counters()["sent"] == 3


async def test_an_agent_that_returns_or_is_cancelled_from_outside_is_reported(host):
    h, ended, changed = host
    await h.open()
    h.start(2)
    await changed.wait()
    assert ended == [(2, None)]
    changed.clear()
    h.start(4)
    await ScriptedAgent.started[4].wait()
    h.tasks[4].cancel()
    await changed.wait()
    assert ended == [(2, None), (4, None)]
    await h.aclose()


async def test_stopped_agents_are_not_failures(host):
    h, ended, _ = host
    await h.open()
    h.start(0)
    h.start(3)
    await ScriptedAgent.started[3].wait()
    await h.stop([0, 3])
    h.stop_soon([])
    await h.aclose()
    assert ended == [] and h.tasks == {}
