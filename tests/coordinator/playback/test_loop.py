"""Playback acceptance on the shipped highway scenario (docs/playback.md) and the medium's invariants."""

from pathlib import Path

import numpy as np
import pytest

from coordinator.playback.loop import Playback
from coordinator.playback.outputs import CRLB_FACTOR
from coordinator.playback.scenario import load_playback_scenario
from coordinator.scenario.shipped import SCENARIOS_DIR


HIGHWAY = SCENARIOS_DIR / "highway.toml"


@pytest.fixture(scope="module")
def highway():
    return load_playback_scenario(HIGHWAY)


def _play(scenario, epochs=None):
    tr = scenario.trajectories()
    pb = Playback(scenario, tr.take_epochs(epochs) if epochs else tr)
    pb.run()
    return pb


def _median(pb, track):
    return np.nanmedian(pb.errors(track))


def _within_5crlb_shares(pb, track):
    """Per vehicle with a fix: the share of its fixes with error <= 5x its CRLB."""
    err = pb.errors(track)
    return [np.mean(err[track.fix[:, j], j] <= CRLB_FACTOR * track.crlb_m[track.fix[:, j], j])
            for j in range(err.shape[1]) if track.fix[:, j].any()]


def test_playback_quick_cooperative_median_below_non_cooperative(highway):
    """The first 10 s of the acceptance run (CI variant): the same claims on 100 epochs."""
    pb = _play(highway, epochs=100)
    coop, noncoop = pb.tracks
    assert coop.cooperative and not noncoop.cooperative
    assert _median(pb, coop) < _median(pb, noncoop)
    both = coop.fix & noncoop.fix  # the same vehicles and epochs: cooperation helps where both have a fix
    assert np.median(pb.errors(coop)[both]) < 0.97 * np.median(pb.errors(noncoop)[both])
    # both modes saw the same medium: same links, same CRLB inputs; coop bounds are never worse
    assert np.all(coop.crlb_m[both] <= noncoop.crlb_m[both] * (1 + 1e-9))
    assert min(_within_5crlb_shares(pb, coop)) >= 0.9


def test_playback_vehicles_enter_and_leave_with_the_trace(highway):
    from coordinator.playback.trajectories import highway as generate

    rng = np.random.default_rng(5)
    tr = generate(vehicles=6, lanes=2, lane_width_m=3.5, length_m=120, duration_s=3.0, rate_hz=10, speed_mps=25,
                  speed_spread_mps=0, lane_change_rate_hz=0, entry_window_s=1.0, rng=rng)
    pb = Playback(highway, tr, modes=(True,))
    pb.run()
    assert pb.started == 6 and pb.stopped == int((~tr.present[-1] & tr.present.any(axis=0)).sum())
    est_present = np.all(np.isfinite(pb.tracks[0].estimate), axis=-1)
    assert not np.any(est_present & ~tr.present)  # no estimate for a vehicle off the road


@pytest.mark.slow
def test_playback_highway_acceptance(highway):
    """docs/playback.md's claims: coop median below non-coop; every vehicle within 5x its CRLB on >= 90% of its fixes."""
    pb = _play(highway)
    coop, noncoop = pb.tracks
    assert _median(pb, coop) < _median(pb, noncoop)
    for track in (coop, noncoop):
        share = _within_5crlb_shares(pb, track)
        assert min(share) >= 0.9, f"{sum(s >= 0.9 for s in share)}/{len(share)} vehicles, worst {min(share):.3f}"


def test_playback_reports_vehicles_without_links_as_outages(highway):
    from coordinator.playback.outputs import playback_summary
    from coordinator.playback.trajectories import platoon

    tr = platoon(vehicles=2, gap_m=10, duration_s=2.9, rate_hz=10, speed_mps=20, lane_y_m=300.0)  # far off the road
    pb = Playback(highway, tr, modes=(False,))
    pb.run()
    s = playback_summary(pb, wall_s=1.0, fcd=None)["modes"]["non_cooperative"]
    assert s["availability"] == 0.0 and s["median_m"] is None
    assert [(o["vehicle"], o["start_s"], o["epochs"]) for o in s["outages"]] == [("p0", 0.0, 30), ("p1", 0.0, 30)]
