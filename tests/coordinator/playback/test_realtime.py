"""``Playback(realtime=True)``: epochs paced by the wall clock, late ones counted, and the estimates
followed live by another Zenoh session (docs/playback.md)."""

import threading

import numpy as np
import pytest

import coordinator.playback.loop as loop_module
from agents.playback.wire import decode_estimate
from coordinator.distributed.launch import free_loopback_endpoint
from coordinator.playback.loop import Playback, local_engine
from coordinator.playback.scenario import load_playback_scenario
from coordinator.playback.trajectories import highway
from coordinator.playback.zenoh_engine import zenoh_engine_factory
from coordinator.scenario.shipped import SCENARIOS_DIR

WAIT_S = 60.0  # a generous bound on any one wait (the machine may be loaded)


@pytest.fixture(scope="module")
def short_highway():
    tr = highway(vehicles=10, lanes=3, lane_width_m=3.5, length_m=60, duration_s=3.0, rate_hz=10, speed_mps=25,
                 speed_spread_mps=2, lane_change_rate_hz=0.05, entry_window_s=1.0, rng=np.random.default_rng(3))
    return load_playback_scenario(SCENARIOS_DIR / "highway.toml"), tr


class FakeTime:
    """A clock that moves only when the playback sleeps or an engine works."""

    def __init__(self) -> None:
        self.now, self.sleeps = 100.0, []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


def test_realtime_paces_epochs_and_counts_the_late_ones(short_highway, monkeypatch):
    scenario, tr = short_highway
    tr = tr.take_epochs(10)  # 10 Hz: slot k is [0.1 k, 0.1 (k + 1)) s after the start
    clock = FakeTime()
    monkeypatch.setattr(loop_module, "time", clock)
    work = {3: 0.25}  # epoch 3 takes 0.25 s, the others 0.04 s

    def slow_engine(n, options):
        engine = local_engine(n, options)
        step = engine.step_epoch

        def timed(e):
            clock.now += work.get(e.epoch, 0.04)
            return step(e)

        engine.step_epoch = timed
        return engine

    paced = Playback(scenario, tr, modes=(True,), engine_factory=slow_engine, realtime=True)
    paced.run()
    # epoch 3 ends 0.15 s after its slot, 4 and 5 start late and end 0.09 and 0.03 s late; 6 catches up
    assert paced.late_epochs == 3 and paced.max_late_s == pytest.approx(0.15)
    assert clock.sleeps[:3] == pytest.approx([0.06] * 3) and clock.sleeps[3] == pytest.approx(0.03)
    assert len(clock.sleeps) == 6  # before epochs 1-3 and 7-9: none before 0, nor before 4-6 (late)
    plain = Playback(scenario, tr, modes=(True,))
    plain.run()
    np.testing.assert_array_equal(paced.tracks[0].estimate, plain.tracks[0].estimate)
    assert plain.late_epochs == 0


def test_a_second_zenoh_session_follows_the_estimates_live(short_highway):
    """A subscriber of vlpnet/*/estimate/* on the coordinator's router gets every vehicle's estimates
    while a realtime playback runs, equal to the trace."""
    import zenoh

    from agents.net.bus import zenoh_config

    scenario, tr = short_highway
    tr = tr.take_epochs(12)
    endpoint = free_loopback_endpoint()
    router_up, listening = threading.Event(), threading.Event()
    make = zenoh_engine_factory(listen=endpoint)

    def factory(n, options):
        engine = make(n, options)
        router_up.set()
        assert listening.wait(WAIT_S)  # the subscriber is declared before the first epoch
        return engine

    pb = Playback(scenario, tr, modes=(True,), engine_factory=factory, realtime=True)
    got, lock, first = [], threading.Lock(), threading.Event()

    def on_sample(sample):
        key = str(sample.key_expr)
        m = decode_estimate(sample.payload.to_bytes(), sender=key.rsplit("/", 1)[1])
        with lock:
            got.append((key, m, pb.epochs_done))
        first.set()

    failure = []

    def play():
        try:
            pb.run()
        except BaseException as exc:  # noqa: BLE001 - the test reports it
            failure.append(exc)

    player = threading.Thread(target=play, daemon=True)
    player.start()
    assert router_up.wait(WAIT_S)
    session = zenoh.open(zenoh_config(mode="client", connect=[endpoint]))
    try:
        sub = session.declare_subscriber("vlpnet/*/estimate/*", on_sample)
        listening.set()
        assert first.wait(WAIT_S)
        player.join(WAIT_S)
        assert not player.is_alive()
        sub.undeclare()
    finally:
        session.close()
    assert not failure and pb.epochs_done == tr.n_epochs
    with lock:
        received = list(got)
    assert any(done < tr.n_epochs for *_, done in received)  # some came in while the run was going on
    assert all("-cooperative/estimate/v" in key for key, *_ in received)
    estimate = pb.tracks[0].estimate
    for key, m, _ in received:
        j = int(m["unit"][1:])
        assert m["time"] == pytest.approx(tr.times_s[m["epoch"]])
        if m["x"] is None:
            assert np.all(np.isnan(estimate[m["epoch"], j]))
        else:
            np.testing.assert_array_equal(m["x"], estimate[m["epoch"], j])
    assert {m["epoch"] for _, m, _ in received} >= {tr.n_epochs - 1}
