"""The playback agents one process hosts: tasks on one event loop, buses on one shared session.

``AgentHost`` starts a ``PlaybackAgent`` for a vehicle when it enters and cancels it when it
leaves. Every agent gets a bus of its own from ``make_bus`` (``ZenohSession.bus``: its own
publishers, subscribers and liveliness token on the process's one Zenoh session, so 50 agents
cost one session and one link to the router, not 50). The coordinator's engine uses a host in
its own process (``vlpnet play --engine zenoh``) or one per worker process (``--processes K``,
``coordinator.playback.workers``).

Every agent task lives in the host's ``asyncio.TaskGroup``. Agents enter and leave with the
vehicles, at the call of code that runs outside the group (the engine's epoch loop, a worker's
command reader), so one serving task holds the group open from ``open()`` to ``aclose()``.

An agent task that ends on its own (an error, a return, or cancelled from outside) is a failure of
the playback: ``on_ended(index, error)`` reports it (error None but for an exception) so that the
engine stops the run naming the vehicle; the agent catches its own error, so one failed vehicle
does not cancel the group's other agents before the engine has said which one failed.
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
        self._group = asyncio.TaskGroup()
        self._closing: asyncio.Future[None] | None = None
        self._serving: asyncio.Task | None = None

    async def open(self) -> None:
        """Enter the host's task group; one serving task holds it until ``aclose``."""
        loop = asyncio.get_running_loop()
        self._closing, entered = loop.create_future(), loop.create_future()

        async def serve() -> None:
            async with self._group:
                entered.set_result(None)
                await self._closing

        self._serving = loop.create_task(serve(), name="vlpnet-play-host")
        await entered

    def start(self, index: int) -> asyncio.Task:
        task = self._group.create_task(self._agent(index), name=f"vlpnet-play-{vehicle_name(index)}")
        self.tasks[index] = task
        return task

    def stop_soon(self, indices) -> None:
        """``stop`` as a task of the group, for a caller that cannot wait (a command reader)."""
        self._group.create_task(self.stop(indices))

    async def _agent(self, index: int) -> None:
        bus = self.make_bus()
        agent = self.agents[index] = PlaybackAgent(bus, self.run_id, index, self.n_vehicles, self.options)
        me, error = asyncio.current_task(), None
        try:
            await agent.run()
        except asyncio.CancelledError:
            if self.tasks.get(index) is me:  # cancelled, but not by stop(): the vehicle is lost
                self.on_ended(index, None)
            raise
        except Exception as exc:  # reported below; it must not cancel the other vehicles' agents
            error = exc
        finally:
            for k, v in self.agents.pop(index).counters.items():
                self._stopped[k] += v
            await bus.aclose()
        if self.tasks.get(index) is me:  # ended on its own, not stopped by the host
            self.on_ended(index, error)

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
        """Stop every agent, then leave the task group."""
        await self.stop(list(self.tasks))
        if self._serving is not None:
            if not self._closing.done():
                self._closing.set_result(None)
            await self._serving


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
