"""The playback agent's re-sender (agents/playback_runtime.py): what recovers lost iterates must not die."""

import asyncio

import numpy as np
import pytest

import agents.playback_runtime as runtime
from agents.bus import MemoryBus, MemoryHub
from agents.playback_runtime import PlaybackAgent
from agents.playback_tracker import TrackerOptions
from agents.playback_wire import decode_track


class FlakyBus(MemoryBus):
    """Fails the first ``failures`` sends, then delivers."""

    def __init__(self, hub: MemoryHub, failures: int) -> None:
        super().__init__(hub)
        self.failures = failures

    def publish(self, key: str, payload: bytes) -> None:
        if self.failures:
            self.failures -= 1
            raise RuntimeError("congested")
        super().publish(key, payload)


@pytest.mark.asyncio
async def test_resender_counts_failed_sends_and_keeps_resending(monkeypatch):
    monkeypatch.setattr(runtime, "RESEND_S", 0.01)
    hub = MemoryHub()
    agent = PlaybackAgent(FlakyBus(hub, failures=3), "run", 4, 10, TrackerOptions())
    got = []
    MemoryBus(hub).subscribe(agent.play_keys.track(agent.unit), lambda key, payload: got.append(payload))
    agent._played, agent._history = 7, [np.array([1.0, 2.0])]  # an epoch under way, x^(0) sent
    task = asyncio.get_running_loop().create_task(agent._resender())
    await asyncio.sleep(0.2)
    assert not task.done()  # it survived the failed sends
    task.cancel()
    assert agent.counters["send_failed"] == 3 and agent.counters["sent"] >= 2
    m = decode_track(got[-1], sender="v4")
    assert m["epoch"] == 7 and m["iter"] == 0 and m["history"] is not None and m["heard"] is not None
