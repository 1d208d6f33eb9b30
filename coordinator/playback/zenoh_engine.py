"""The Zenoh ``PlaybackEngine`` (``vlpnet play --engine zenoh``): one asyncio agent per vehicle.

Topology as in ``coordinator.distributed.launch``: this engine's session is a Zenoh router on a free
``tcp/127.0.0.1`` port (nothing beyond loopback) and acts as the coordinator and the medium;
every vehicle's ``agents.playback.runtime.PlaybackAgent`` is a task with its own client session,
started when the vehicle enters and cancelled (session closed) when it leaves. The coordinator
watches the liveliness tokens ``alive/agent/<vehicle>``: an agent gets its first input once its
token is seen, and its stop counts once the token is gone. Per epoch the medium publishes each
running vehicle only its own measurements, odometry and link hardware (``play/<vehicle>``) as a
critical message (ahead of the iterates, never dropped for congestion: a lost input leaves an
agent idle, and its re-sends would compete with every agent's iterates), and the epoch ends
when every running agent has published its final iterate (``track/<vehicle>``).

``step_epoch`` is synchronous (the ``PlaybackEngine`` protocol): the engine owns an event loop
and runs it for the duration of each epoch; Zenoh callbacks queued in between are delivered then.
The agents' tasks live in one ``asyncio.TaskGroup``, held open from the engine's construction
to ``close()`` by its one root task (``_serve``), which ``close()`` awaits. The handlers and every
agent task's end notify ``ZenohPlaybackEngine.changes`` (``agents.net.waiting``); the engine
waits on it for tokens, final iterates and failed agents.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
from collections.abc import Callable

import numpy as np

from agents.net.bus import ZenohBus, zenoh_config
from agents.net.waiting import Changes
from agents.playback.engine import EpochInput, EpochOutput, PlaybackError
from agents.playback.tracker import TrackerOptions
from agents.playback.runtime import PlaybackAgent
from agents.playback.wire import PlayKeys, decode_track, encode_play, vehicle_name
from agents.net.wire import Keys, WireError

__all__ = ["ZenohPlaybackEngine", "zenoh_engine"]

EPOCH_TIMEOUT_S = 120.0  # an epoch whose agents have not all answered by then fails with their names
MEMBERSHIP_TIMEOUT_S = 20.0  # how long a token may take to appear or vanish
RESEND_INPUT_S = 2.0  # inputs are re-sent to agents that have not answered after this long (agents skip repeats)
# 100 sessions in one busy process can miss 2 s keep-alives and drop each other. The engine owns
# its agents' tasks and sees them fail directly, so a long lease costs nothing; stops are seen at
# once (tokens are undeclared).
LEASE_MS = 10_000


def zenoh_engine(n_vehicles: int, options: TrackerOptions) -> "ZenohPlaybackEngine":
    """The ``EngineFactory`` of ``--engine zenoh``."""
    return ZenohPlaybackEngine(n_vehicles, options)


class ZenohPlaybackEngine:
    """Vehicles' agents as asyncio tasks over Zenoh; ``close()`` ends every task and session."""

    def __init__(self, n_vehicles: int, options: TrackerOptions, *, lease_ms: int = LEASE_MS) -> None:
        from coordinator.distributed.launch import free_loopback_endpoint

        self.n_vehicles, self.options, self.lease_ms = n_vehicles, options, lease_ms
        self.run_id = f"play-{secrets.token_hex(4)}"
        self.keys = Keys(self.run_id)
        self.play_keys = PlayKeys(self.keys.root)
        self.endpoint = free_loopback_endpoint()
        self.loop = asyncio.new_event_loop()
        self.hub = ZenohBus(zenoh_config(mode="router", listen=[self.endpoint], lease_ms=lease_ms), self.loop)
        self.alive: set[str] = set()
        self.tasks: dict[int, asyncio.Task] = {}
        self.messages = {"published": 0, "received": 0, "invalid": 0}
        self.membership = {"started": 0, "stopped": 0, "stop_unobserved": 0, "token_lost": 0}
        self.agents: dict[int, PlaybackAgent] = {}
        self._agent_totals = {"sent": 0, "received": 0, "invalid": 0, "send_failed": 0}  # agents that stopped
        self._finals: dict[int, tuple[np.ndarray | None, int]] = {}
        self._epoch = -1
        self.changes = Changes()  # notified by the handlers and when an agent's task ends
        self.closed = False
        self._closing = asyncio.Event()  # close(): the task group may end
        self._tg: asyncio.TaskGroup | None = None
        started = self.loop.create_future()
        self._root = self.loop.create_task(self._serve(started), name=f"vlpnet-play-{self.run_id}")
        self.loop.run_until_complete(asyncio.wait([started, self._root], return_when=asyncio.FIRST_COMPLETED))
        if not started.done():
            self._root.result()  # raises why the hub could not attach

    async def _serve(self, started: asyncio.Future) -> None:
        """Attach the hub, then hold the agents' task group open until close()."""
        self.hub.subscribe(self.play_keys.track(), self._on_track)
        self.hub.watch(self.keys.alive("agent"), self._on_alive)
        self.hub.declare_token(self.keys.alive("coordinator", self.run_id))
        async with asyncio.TaskGroup() as tg:
            self._tg = tg
            started.set_result(None)
            await self._closing.wait()

    # --- receiving -----------------------------------------------------------------------------
    def _on_track(self, key: str, payload: bytes) -> None:
        self.messages["received"] += 1
        try:
            m = decode_track(payload, sender=Keys.last_chunk(key))
        except WireError:
            self.messages["invalid"] += 1
            return
        if m["final"] and m["epoch"] == self._epoch:
            with contextlib.suppress(ValueError):
                self._finals[int(m["unit"][1:])] = (m["x"], m["iter"])
            self.changes.notify()

    def _on_alive(self, key: str, alive: bool) -> None:
        name = Keys.last_chunk(key)
        if not alive and name in self.alive and name[1:].isdigit() and int(name[1:]) in self.tasks:
            self.membership["token_lost"] += 1  # a running agent's session dropped (e.g. a missed lease)
        (self.alive.add if alive else self.alive.discard)(name)
        self.changes.notify()

    def _ended(self) -> list[tuple[int, asyncio.Task]]:
        """The running vehicles whose agent task has ended, those that failed with an error first."""
        return sorted(((j, t) for j, t in self.tasks.items() if t.done()), key=lambda jt: jt[1].cancelled())

    async def _until(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until ready() (True) or timeout_s (False); a failed agent task raises its error."""
        try:
            await self.changes.wait_for(lambda: ready() or bool(self._ended()), timeout_s)
        except TimeoutError:
            return False
        if ready():
            return True
        j, t = self._ended()[0]
        exc = None if t.cancelled() else t.exception()
        raise PlaybackError(f"agent of vehicle {j} ended during the playback: {exc!r}")

    # --- membership ----------------------------------------------------------------------------
    async def _agent(self, index: int) -> None:
        bus = ZenohBus(zenoh_config(mode="client", connect=[self.endpoint], lease_ms=self.lease_ms), self.loop)
        agent = self.agents[index] = PlaybackAgent(bus, self.run_id, index, self.n_vehicles, self.options)
        try:
            await agent.run()
        finally:
            for k, v in self.agents.pop(index).counters.items():
                self._agent_totals[k] += v
            await bus.aclose()

    async def _stop(self, indices: np.ndarray) -> None:
        tasks = [self.tasks.pop(int(j)) for j in indices]
        for t in tasks:
            t.cancel()
        if tasks:
            await asyncio.wait(tasks)
        names = {vehicle_name(int(j)) for j in indices}
        if not await self._until(lambda: not names & self.alive, MEMBERSHIP_TIMEOUT_S):
            self.membership["stop_unobserved"] += len(names & self.alive)
        self.membership["stopped"] += len(tasks)

    async def _start(self, indices: np.ndarray) -> None:
        for j in indices:
            task = self._tg.create_task(self._agent(int(j)), name=f"vlpnet-play-{vehicle_name(int(j))}")
            task.add_done_callback(lambda _: self.changes.notify())
            self.tasks[int(j)] = task
        names = {vehicle_name(int(j)) for j in indices}
        if not await self._until(lambda: names <= self.alive, MEMBERSHIP_TIMEOUT_S):
            raise PlaybackError(f"agents {sorted(names - self.alive)} did not come up within {MEMBERSHIP_TIMEOUT_S:.0f} s")
        self.membership["started"] += len(indices)

    # --- one epoch -----------------------------------------------------------------------------
    def step_epoch(self, epoch: EpochInput) -> EpochOutput:
        return self.loop.run_until_complete(self._step(epoch))

    async def _step(self, e: EpochInput) -> EpochOutput:
        present = np.asarray(e.present, bool)
        running = np.zeros(self.n_vehicles, bool)
        running[list(self.tasks)] = True
        started, stopped = np.flatnonzero(present & ~running), np.flatnonzero(~present & running)
        await self._stop(stopped)
        await self._start(started)
        self._epoch, self._finals = e.epoch, {}
        missing = np.flatnonzero(present)
        deadline = self.loop.time() + EPOCH_TIMEOUT_S
        while len(missing):  # (re-)send the inputs of vehicles that have not answered yet
            if self.loop.time() >= deadline:
                states = "; ".join(self.agents[int(j)].state() for j in missing[:4] if int(j) in self.agents)
                raise PlaybackError(f"epoch {e.epoch}: no estimate from vehicles {missing[:10].tolist()} "
                                   f"within {EPOCH_TIMEOUT_S:.0f} s ({states})")
            self._publish_inputs(e, missing)
            await self._until(lambda: len(self._finals) == len(self.tasks), RESEND_INPUT_S)
            missing = np.array(sorted(set(self.tasks) - set(self._finals)), dtype=np.intp)
        estimate = np.full((self.n_vehicles, 2), np.nan)
        for j, (x, _) in self._finals.items():
            if x is not None:
                estimate[j] = x
        iterations = max((it for _, it in self._finals.values()), default=0)
        return EpochOutput(estimate=estimate, started=started, stopped=stopped, iterations=iterations)

    def _publish_inputs(self, e: EpochInput, vehicles: np.ndarray) -> None:
        """The medium: each vehicle its own links' RSS, hardware and odometry, nothing else."""
        net = e.network
        pd = np.column_stack([net.pd_offset, net.pd_normal, net.pd_area_m2])[net.link_pd]
        em = np.column_stack([net.emitter_offset, net.emitter_normal, net.emitter_power_w,
                              net.emitter_order])[net.link_emitter]
        rx, tx, rss, sigma = net.link_rx_unit, net.link_tx_unit, np.asarray(e.measurements, float), e.sigma_w
        order = np.argsort(rx, kind="stable")
        bounds = np.searchsorted(rx[order], np.arange(self.n_vehicles + 1))
        for j in vehicles:  # one message per vehicle: the loop is over recipients, not links
            links = order[bounds[j]:bounds[j + 1]]
            self.hub.publish(self.play_keys.play(vehicle_name(int(j))), encode_play(
                vehicle_name(int(j)), e.epoch, e.dt_s, e.speed_mps[j], e.heading_rad[j], rss[links], sigma[links], tx[links],
                pd[links], em[links]), critical=True)
            self.messages["published"] += 1

    def stats(self) -> dict:
        """The coordinator's and the agents' message counters and the membership changes seen."""
        agents = dict(self._agent_totals)
        for a in self.agents.values():
            for k, v in a.counters.items():
                agents[k] += v
        return {"coordinator": dict(self.messages), "agents": agents, "membership": dict(self.membership)}

    def close(self) -> None:
        """Cancel every agent (their sessions close), then close the hub and the loop."""
        if self.closed:
            return
        self.closed = True
        try:
            for t in self.tasks.values():
                t.cancel()
            self._closing.set()
            self.loop.run_until_complete(asyncio.wait([self._root], timeout=10.0))
            if self._root.done() and not self._root.cancelled():
                self._root.exception()  # an agent's failure, already raised by step_epoch as a PlaybackError
            self.tasks.clear()
            self.loop.run_until_complete(self.hub.aclose())
        finally:
            self.loop.close()
