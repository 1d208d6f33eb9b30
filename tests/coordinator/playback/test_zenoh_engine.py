"""The Zenoh playback engine gives the local engine's trace (acceptance, docs/playback.md)."""

from pathlib import Path

import numpy as np
import pytest

from coordinator.playback.loop import Playback
from coordinator.playback.scenario import load_playback_scenario
from coordinator.playback.zenoh_engine import zenoh_engine, zenoh_engine_factory
from coordinator.playback.trajectories import highway
from coordinator.scenario.shipped import SCENARIOS_DIR

HIGHWAY = SCENARIOS_DIR / "highway.toml"


@pytest.fixture(scope="module")
def short_highway():
    """10 vehicles on 60 m over 3 s: they enter within the first second and leave after about 2.4 s."""
    tr = highway(vehicles=10, lanes=3, lane_width_m=3.5, length_m=60, duration_s=3.0, rate_hz=10, speed_mps=25,
                 speed_spread_mps=2, lane_change_rate_hz=0.05, entry_window_s=1.0, rng=np.random.default_rng(3))
    return load_playback_scenario(HIGHWAY), tr


@pytest.mark.parametrize("algorithm", ["csgp-ml", "csgp"])
def test_zenoh_engine_trace_equals_local_engine(short_highway, algorithm):
    scenario, tr = short_highway
    scenario = scenario.with_tracking(algorithm=algorithm)
    local = Playback(scenario, tr, modes=(True, False))
    local.run()
    zen = Playback(scenario, tr, modes=(True, False), engine_factory=zenoh_engine, engine_name="zenoh")
    zen.run()
    assert zen.epochs_done == local.epochs_done == tr.n_epochs
    assert (zen.started, zen.stopped) == (local.started, local.stopped)
    assert local.started == 10 and local.stopped > 0  # vehicles entered and left during the trace
    for a, b in zip(local.tracks, zen.tracks):
        has = np.isfinite(a.estimate)
        assert np.array_equal(has, np.isfinite(b.estimate))
        assert has[..., 0].sum() > 100
        assert np.max(np.abs(a.estimate[has] - b.estimate[has])) <= 1e-9
        assert np.array_equal(a.iterations, b.iterations)


def _recording_factory(engines):
    def factory(n, options):
        engines.append(zenoh_engine(n, options))
        return engines[-1]

    return factory


def test_zenoh_engine_drops_and_counts_invalid_messages(short_highway):
    scenario, tr = short_highway
    tr = tr.take_epochs(8)
    local = Playback(scenario, tr, modes=(True,))
    local.run()
    engines = []

    def garbage(k, n):  # after epoch 2: junk on an agent's input key, its iterates and its estimates
        if k == 2:
            e = engines[0]
            running = min(e.tasks)
            e.hub.publish(e.play_keys.play(f"v{running}"), b"\x93not a map")
            e.hub.publish(e.play_keys.track(f"v{running}"), b"\x81\xa1v\x01")
            e.hub.publish(e.play_keys.estimate(f"v{running}"), b"\x81\xa1v\x01")

    zen = Playback(scenario, tr, modes=(True,), engine_factory=_recording_factory(engines))
    zen.run(progress=garbage)
    assert engines[0].messages["invalid"] >= 1 and engines[0].closed
    has = np.isfinite(local.tracks[0].estimate)
    assert np.max(np.abs(local.tracks[0].estimate[has] - zen.tracks[0].estimate[has])) <= 1e-9


def test_zenoh_engine_dead_agent_fails_naming_the_vehicle(short_highway):
    scenario, tr = short_highway
    engines = []

    def crash(k, n):
        if k == 3:
            engines[0].tasks[min(engines[0].tasks)].cancel()

    pb = Playback(scenario, tr.take_epochs(8), modes=(True,), engine_factory=_recording_factory(engines))
    with pytest.raises(RuntimeError, match=r"agent of vehicle \d+ ended"):
        pb.run(progress=crash)
    assert pb.epochs_done == 3 and engines[0].closed and not engines[0].tasks


def test_zenoh_engine_agents_subscribe_only_to_what_they_use(short_highway):
    """Cooperative agents follow the vehicles they hear; non-cooperative ones receive no iterates."""
    scenario, tr = short_highway
    engines = []
    followed = []  # per epoch, per mode: the subscriptions of all its agents

    def look(k, n):
        followed.append([sum(len(a._subscriptions) for a in e.agents.values()) for e in engines])

    pb = Playback(scenario, tr.take_epochs(12), modes=(True, False), engine_factory=_recording_factory(engines))
    pb.run(progress=look)
    coop, non_coop = pb.engine_stats
    assert any(coop for coop, _ in followed) and not any(non_coop for _, non_coop in followed)
    assert coop["agents"]["received"] > 0 and non_coop["agents"]["received"] == 0


def test_zenoh_engine_in_worker_processes_equals_local_engine(short_highway):
    """--processes 2: the agents in two worker processes, the coordinator here; same trace."""
    scenario, tr = short_highway
    tr = tr.take_epochs(14)
    local = Playback(scenario, tr, modes=(True, False))
    local.run()
    zen = Playback(scenario, tr, modes=(True, False), engine_factory=zenoh_engine_factory(processes=2))
    zen.run()
    assert zen.epochs_done == tr.n_epochs and (zen.started, zen.stopped) == (local.started, local.stopped)
    for a, b in zip(local.tracks, zen.tracks):
        has = np.isfinite(a.estimate)
        assert np.array_equal(has, np.isfinite(b.estimate)) and has.any()
        assert np.max(np.abs(a.estimate[has] - b.estimate[has])) <= 1e-9
    coop, _ = zen.engine_stats
    assert coop["agents"]["sent"] > 0 and coop["membership"]["started"] == local.started


def test_zenoh_engine_worker_agent_failure_names_the_vehicle(short_highway):
    scenario, tr = short_highway
    engines = []

    def make(n, options):
        engines.append(zenoh_engine_factory(processes=1)(n, options))
        return engines[-1]

    def kill(k, n):  # a worker process dies under its agents
        if k == 3:
            engines[0].workers[0][0].kill()

    pb = Playback(scenario, tr.take_epochs(8), modes=(True,), engine_factory=make)
    with pytest.raises(RuntimeError, match=r"agent of vehicle \d+ ended.*worker process 0 exited"):
        pb.run(progress=kill)
    assert pb.epochs_done == 3 and engines[0].closed
