"""Launch a distributed run: the hub, the medium, the anchor beacons and one agent per unit.

Topology: the coordinator's Zenoh session is the hub, in router mode, listening on explicit
endpoints (by default one free ``tcp/127.0.0.1`` port chosen at start, so parallel runs never
collide); every node is a client of it with its own session, in this process (asyncio tasks) or
in its own OS process (``spawn``). A peer-mode hub does not forward between its spokes
(spec/zenoh_rerun_stack_notes.md §3), hence router + clients. Multicast scouting is off, every key
lives under ``vlpnet/<run-id>/``. Nodes named in ``remote`` are started by hand elsewhere
(``vlpnet medium|anchor|agent ... --connect <hub endpoint>``); the coordinator waits for them.

Faults of the scenario ([[faults]]) hit a unit when it has published iteration ``at_iteration``;
SIGINT (or the wall-clock limit) ends the run early with the iterates so far.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import signal
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.net.bus import ZenohBus, zenoh_config
from anchors.estimators.base import EstimateResult, Status
from anchors.node import beacons_of
from channel.measurements import draw_measurements
from coordinator.distributed.agent_specs import agent_specs
from coordinator.distributed.collector import Collector, RoundsResult
from coordinator.run.metrics import position_errors
from coordinator.distributed.nodes import medium_for
from coordinator.run.runner import RunOutcome, RunSpec, bounds, initial_estimates
from coordinator.scenario.model import Scenario
from coordinator.distributed.supervisor import Supervisor
from agents.net.wire import Keys, encode_stop

__all__ = ["LaunchOptions", "DistributedOutcome", "run_distributed", "free_loopback_endpoint"]

Progress = Callable[[int, int, int, int], None]  # (iteration, n_max, units alive, messages)


def free_loopback_endpoint() -> str:
    """``tcp/127.0.0.1:<port>`` with a port the kernel just reported free."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@dataclass(frozen=True)
class LaunchOptions:
    processes: bool = False  # one OS process per node instead of asyncio tasks
    run_id: str | None = None  # default: a random id
    listen: tuple[str, ...] = ()  # hub endpoints; default: a free loopback port
    connect: tuple[str, ...] = ()  # routers the hub connects to (e.g. a zenohd)
    remote: tuple[str, ...] = ()  # nodes started by hand: unit ids, anchor ids or "medium"
    timeout_s: float = 600.0  # wall-clock limit of the iterations
    ready_timeout_s: float = 60.0  # how long to wait for every agent to be ready


@dataclass(frozen=True, eq=False)
class DistributedOutcome:
    outcome: RunOutcome
    run_id: str
    endpoints: tuple[str, ...]
    mode: str  # "tasks" | "processes"
    units: dict[str, dict[str, Any]]  # per unit: messages, downtime, losses, rejoins
    faults: list[dict[str, Any]]  # what was injected, when
    messages: dict[str, int]
    errors: dict[str, str] = field(default_factory=dict)  # nodes that failed
    stop_reason: str = "converged"


def run_distributed(scenario: Scenario, spec: RunSpec = RunSpec(), options: LaunchOptions = LaunchOptions(), *,
                    progress: Progress | None = None) -> DistributedOutcome:
    """Run ``scenario`` over Zenoh; SIGINT ends it early with a partial, valid outcome."""
    return asyncio.run(_run(scenario, spec, options, progress))


class _Faults:
    """The scenario's [[faults]], applied once each when their unit reaches their iteration."""

    def __init__(self, scenario: Scenario, supervisor: Supervisor, tg: asyncio.TaskGroup, t0: float) -> None:
        self.pending = list(scenario.spec.faults)
        self.sup, self.tg, self.t0 = supervisor, tg, t0
        self.events: list[dict[str, Any]] = []
        self.restarts: list[asyncio.Task] = []

    async def at(self, unit: str, iteration: int) -> None:
        for f in [f for f in self.pending if f.unit == unit and iteration >= f.at_iteration]:
            self.pending.remove(f)
            if unit not in self.sup.handles:
                continue  # a remote unit: not ours to kill
            (self.sup.kill if f.kind == "crash" else self.sup.freeze)(unit)
            event = {"unit": unit, "kind": f.kind, "at_iteration": iteration, "t_s": round(time.monotonic() - self.t0, 4),
                     "restart_after_s": f.restart_after_s}
            self.events.append(event)
            if f.restart_after_s is not None:
                self.restarts.append(self.tg.create_task(self._restart(unit, f.restart_after_s, event)))

    async def _restart(self, unit: str, after_s: float, event: dict[str, Any]) -> None:
        await asyncio.sleep(after_s)
        await self.sup.restart(unit)
        event["restarted_t_s"] = round(time.monotonic() - self.t0, 4)

    async def settle(self, collector: Collector, timeout_s: float) -> bool:
        """Before convergence is declared: wait for pending restarts to rejoin; True if one did."""
        waiting = [e["unit"] for e in self.events if e["restart_after_s"] is not None and not e.get("rejoined")]
        if not waiting:
            return False
        await asyncio.gather(*self.restarts, return_exceptions=True)
        await collector.until(lambda: all(collector.records[u].ready for u in waiting), timeout_s)
        for e in self.events:
            if e["unit"] in waiting:
                e["rejoined"] = collector.records[e["unit"]].ready
        return any(collector.records[u].ready for u in waiting)


async def _run(scenario: Scenario, spec: RunSpec, opts: LaunchOptions, progress: Progress | None) -> DistributedOutcome:
    algo = scenario.algorithm
    name = spec.algorithm or algo.name
    if name not in ("csgp", "ccgp"):
        raise ValueError(f"the zenoh engine runs csgp or ccgp, not {name!r}")
    if spec.trials != 1:
        raise ValueError("the zenoh engine runs one trial")
    cooperative = algo.cooperative if spec.cooperative is None else spec.cooperative
    seed = scenario.seed if spec.seed is None else spec.seed
    network, truth = scenario.network(), scenario.truth
    z0 = initial_estimates(scenario, draw_measurements(network, truth, scenario.noise_model(), seed=seed, trials=1))
    specs = agent_specs(scenario, z0[0], algorithm=name, cooperative=cooperative, seed=seed)
    run_id = opts.run_id or f"run-{secrets.token_hex(4)}"
    keys = Keys(run_id)
    listen = opts.listen or (free_loopback_endpoint(),)
    lease_ms = scenario.spec.comms.lease_ms
    hub = ZenohBus(zenoh_config(mode="router", listen=listen, connect=opts.connect, lease_ms=lease_ms))
    collector = Collector(hub, keys, specs, z0[0])
    collector.attach()
    start = time.perf_counter()
    history: list[np.ndarray] = []
    result: RoundsResult | None = None
    stop_reason = "done"
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    with contextlib.suppress(RuntimeError, ValueError):  # not in the main thread: no SIGINT handling
        loop.add_signal_handler(signal.SIGINT, stop.set)
    try:
        async with asyncio.TaskGroup() as tg:
            sup = Supervisor(run_id, listen[0], lease_ms=lease_ms, processes=opts.processes, tg=tg)
            faults = _Faults(scenario, sup, tg, collector.t0)
            _start_nodes(sup, scenario, seed, specs, set(opts.remote))

            def tick(n: int, members: list[str]) -> None:
                if progress is not None:
                    sent = sum(r.est_messages for r in collector.records.values())
                    progress(n, algo.max_iterations, len(members), sent)

            async def drive() -> RoundsResult | Exception:
                try:
                    missing = await collector.wait_ready(opts.ready_timeout_s)
                    if missing:
                        raise TimeoutError(f"units not ready after {opts.ready_timeout_s:g} s: {', '.join(missing)}")
                    if algo.schedule == "asynchronous":
                        return await collector.drive_asynchronous(faults.at, tick)
                    return await collector.drive_rounds(lambda n: _round_faults(faults, collector, n), tick, history,
                                                        lambda: faults.settle(collector, opts.ready_timeout_s))
                except Exception as exc:  # reported as the stop reason; the nodes still get shut down
                    return exc

            driver = tg.create_task(drive())
            stopper = tg.create_task(stop.wait())
            done, _ = await asyncio.wait([driver, stopper], timeout=opts.timeout_s, return_when=asyncio.FIRST_COMPLETED)
            if driver in done and isinstance(driver.result(), RoundsResult):
                result = driver.result()
                stop_reason = "converged" if result.converged else "max_iterations"
            elif driver in done:
                stop_reason = f"failed: {driver.result()}"
            else:
                stop_reason = "interrupted" if stop.is_set() else "timeout"
            for t in (driver, stopper, *faults.restarts):
                t.cancel()
            collector.stopping = True
            hub.publish(keys.stop, encode_stop(stop_reason), critical=True)
            live = [u for u in collector.units if collector.records[u].alive]
            hurry = stop_reason == "interrupted"  # SIGINT: every process must be gone within 5 s
            await collector.until(lambda: all(collector.records[u].counters.get("reports") for u in live),
                                  0.5 if hurry else 2.0)
            await sup.aclose(grace_s=1.5 if hurry else 2.0)
    finally:
        with contextlib.suppress(RuntimeError, ValueError):
            loop.remove_signal_handler(signal.SIGINT)
        collector.finish_downtime()
        await hub.aclose()
    wall = time.perf_counter() - start
    if result is None:
        result = _partial(collector, history)
    complete = stop_reason in ("converged", "max_iterations")
    return _outcome(scenario, collector, result, z0, name, cooperative, seed, wall, complete, run_id, listen,
                    opts, faults.events, sup.errors, stop_reason)


async def _round_faults(faults: _Faults, collector: Collector, n: int) -> None:
    for u in collector.units:
        if n in collector.records[u].estimates:
            await faults.at(u, n)


def _start_nodes(sup: Supervisor, scenario: Scenario, seed: int, specs: dict, remote: set[str]) -> None:
    """Medium, beacons, agents; with processes, the medium's process also runs the beacons."""
    beacons = [b for b in beacons_of(scenario.network()) if b.anchor_id not in remote]
    if "medium" not in remote:
        payload = {"raw": scenario.raw, "source": scenario.source, "seed": seed}
        if sup.processes:
            sup.start("medium", "medium", None, {**payload, "beacons": [b.as_dict() for b in beacons]})
            beacons = []
        else:
            sup.start("medium", "medium", medium_for(scenario.raw, scenario.source, seed), payload)
    for b in beacons:
        sup.start(b.anchor_id, "anchor", b, {"beacons": [b.as_dict()]})
    for unit in specs:
        if unit not in remote:
            sup.start(unit, "agent", unit, {})


def _partial(collector: Collector, history: list[np.ndarray]) -> RoundsResult:
    """What an interrupted run had collected."""
    if collector.schedule == "asynchronous" or not history:
        return collector.asynchronous_history()
    h = np.array(history)
    steps = np.sqrt(np.sum(np.diff(h[:, :, : collector.dim], axis=0) ** 2, axis=(1, 2)))
    return RoundsResult(h, steps / len(collector.units), steps, False, len(h) - 1)


def _outcome(scenario, collector, r: RoundsResult, z0, name, cooperative, seed, wall, complete, run_id, listen,
             opts, fault_events, errors, stop_reason) -> DistributedOutcome:
    dim = collector.dim
    hist = r.history[:, :, :dim]
    status = Status.DELTA_REACHED if r.converged else Status.MAX_ITERATIONS
    result = EstimateResult(
        x=hist[-1][None], iterations=np.array([r.iterations]), status=np.array([status]),
        residuals=r.residuals, history=hist[:, None], extras={"interrupted": not complete,
                                                                "step_norms": r.step_norms[None]},
    )
    crlb_c, crlb_nc = bounds(scenario)
    outcome = RunOutcome(
        scenario=scenario, algorithm=name, cooperative=cooperative, seed=seed, result=result, init=z0,
        errors=position_errors(result.x, scenario.truth), crlb_m=crlb_c if cooperative else crlb_nc,
        crlb_coop_m=crlb_c, crlb_noncoop_m=crlb_nc, wall_s=wall, interrupted=not complete,
    )
    units = {}
    for u, rec in collector.records.items():
        c = rec.counters
        units[u] = {
            "sent": c.get("sent", 0), "received": c.get("received", 0), "dropped": c.get("dropped", 0),
            "invalid": c.get("invalid", 0), "reported": bool(c.get("reports")),
            "estimates_at_coordinator": rec.est_messages, "invalid_at_coordinator": rec.invalid,
            "starts": rec.starts, "lost": rec.lost, "rejoined": rec.rejoined, "downtime_s": round(rec.downtime_s, 4),
            "last_iteration": rec.last_iteration,
        }
    messages = {k: sum(v[k] for v in units.values()) for k in ("sent", "received", "dropped", "invalid")}
    messages["invalid"] += collector.invalid_other + sum(v["invalid_at_coordinator"] for v in units.values())
    return DistributedOutcome(outcome=outcome, run_id=run_id, endpoints=tuple(listen),
                              mode="processes" if opts.processes else "tasks", units=units, faults=fault_events,
                              messages=messages, errors=errors, stop_reason=stop_reason)
