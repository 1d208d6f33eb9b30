"""The playback agents one process hosts: tasks on one event loop, buses on one shared session.

``AgentHost`` starts a ``PlaybackAgent`` for a vehicle when it enters and cancels it when it
leaves. Every agent gets a bus of its own from ``make_bus`` (``ZenohSession.bus``: its own
publishers, subscribers and liveliness token on the process's one Zenoh session, so 50 agents
cost one session and one link to the router, not 50). The coordinator's engine uses a host in
its own process (``vlpnet play --engine zenoh``) or one per worker process (``--processes K``,
``coordinator.playback.workers``).

An agent task that ends on its own (an error, or cancelled from outside) is a failure of the
playback: ``on_ended(index, error)`` reports it (error None for a cancellation) so that the
engine stops the run naming the vehicle.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from agents.net.bus import Bus
from agents.playback.runtime import PlaybackAgent
from agents.playback.tracker import TrackerOptions
from agents.playback.wire import vehicle_name

__all__ = ["AgentHost", "COUNTERS", "warm_up"]

COUNTERS = ("sent", "received", "invalid", "send_failed")


class AgentHost:
    """``host.start(j)`` / ``await host.stop(js)``; ``await host.aclose()`` ends every agent."""

    def __init__(self, make_bus: Callable[[], Bus], run_id: str, n_vehicles: int, options: TrackerOptions, *,
                 on_ended: Callable[[int, BaseException | None], None]) -> None:
        self.make_bus, self.run_id, self.n_vehicles, self.options = make_bus, run_id, n_vehicles, options
        self.on_ended = on_ended
        self.tasks: dict[int, asyncio.Task] = {}
        self.agents: dict[int, PlaybackAgent] = {}
        self._stopped = dict.fromkeys(COUNTERS, 0)  # counters of the agents that stopped

    def start(self, index: int) -> asyncio.Task:
        task = asyncio.get_running_loop().create_task(self._agent(index), name=f"vlpnet-play-{vehicle_name(index)}")
        task.add_done_callback(lambda t: self._done(index, t))
        self.tasks[index] = task
        return task

    def _done(self, index: int, task: asyncio.Task) -> None:
        if self.tasks.get(index) is task:  # not stopped by the host: the agent failed or was killed
            self.on_ended(index, None if task.cancelled() else task.exception())

    async def _agent(self, index: int) -> None:
        bus = self.make_bus()
        agent = self.agents[index] = PlaybackAgent(bus, self.run_id, index, self.n_vehicles, self.options)
        try:
            await agent.run()
        finally:
            for k, v in self.agents.pop(index).counters.items():
                self._stopped[k] += v
            await bus.aclose()

    async def stop(self, indices) -> None:
        """Cancel the agents of ``indices`` and wait until their buses are closed (tokens gone)."""
        tasks = [self.tasks.pop(int(j)) for j in indices if int(j) in self.tasks]
        for t in tasks:
            t.cancel()
        if tasks:
            await asyncio.wait(tasks)

    def counters(self) -> dict[str, int]:
        """The message counters of every agent this host ran, running or stopped."""
        out = dict(self._stopped)
        for a in self.agents.values():
            for k, v in a.counters.items():
                out[k] += v
        return out

    async def aclose(self) -> None:
        await self.stop(list(self.tasks))


def warm_up(options: TrackerOptions) -> None:
    """Load the compiled updates (numba's cache, or a compilation) before the first epoch: a
    vehicle under one street light, solved once at once and once step by step. Without it the
    first epoch of a process pays for the loading (about a second), and a realtime run starts late."""
    import numpy as np

    from agents.playback.runtime import local_link_network
    from agents.playback.tracker import EpochSolver, epoch_problem

    e = {"tx": np.array([-1]), "pd": np.array([[0.0, 0.0, 1.5, 0.0, 0.0, 1.0, 1e-4]]),
         "em": np.array([[0.0, 0.0, 8.0, 0.0, 0.0, -1.0, 20.0, 1.0]]), "rss": np.array([1e-6]),
         "sigma": np.array([1e-8])}
    net, _, links = local_link_network(e)
    problem = epoch_problem(net, links["rss"], links["sigma"], np.zeros(1, bool), options,
                            broadcast=links["broadcast"])
    for first in (True, False):
        solver = EpochSolver(problem, np.array([0]), np.array([[0.5, 0.5]]), np.array([first]), options)
        solver.run() if first else solver.step(0)
