import numpy as np

from agents.playback.engine import EpochInput, LocalPlaybackEngine
from agents.playback.tracker import TrackerOptions


def test_local_engine_noiseless_tracking_converges_to_truth(road_fleet, road_epoch):
    fleet = road_fleet(3)
    centre = np.array([[40.0, -1.75], [52.0, -1.75], [47.0, 1.75]])
    engine = LocalPlaybackEngine(3, TrackerOptions(iterations=20, first_iterations=400))
    present = np.ones(3, bool)
    out = engine.step_epoch(road_epoch(fleet, 0, centre, present))
    for k in range(1, 30):  # drive at 20 m/s along +x with exact odometry
        centre = centre + [2.0, 0.0]
        out = engine.step_epoch(road_epoch(fleet, k, centre, present, speed=np.full(3, 20.0)))
    np.testing.assert_allclose(out.estimate, centre, atol=0.05)


def test_local_engine_starts_and_stops_agents_with_the_trace(road_fleet, road_epoch):
    fleet = road_fleet(2)
    centre = np.array([[40.0, -1.75], [60.0, 1.75]])
    engine = LocalPlaybackEngine(2, TrackerOptions())
    out = engine.step_epoch(road_epoch(fleet, 0, centre, np.array([True, False])))
    assert out.started.tolist() == [0] and out.stopped.tolist() == []
    assert np.all(np.isfinite(out.estimate[0])) and np.all(np.isnan(out.estimate[1]))
    out = engine.step_epoch(road_epoch(fleet, 1, centre, np.array([False, True])))
    assert out.started.tolist() == [1] and out.stopped.tolist() == [0]
    assert np.all(np.isnan(out.estimate[0])) and np.all(np.isfinite(out.estimate[1]))


def test_local_engine_vehicle_without_anchor_has_no_estimate(road_fleet, road_epoch):
    fleet = road_fleet(1)
    out = LocalPlaybackEngine(1, TrackerOptions()).step_epoch(road_epoch(fleet, 0, np.array([[900.0, 0.0]]), np.ones(1, bool)))
    assert out.iterations == 0 and np.all(np.isnan(out.estimate))


def test_local_engine_non_cooperative_ignores_v2v_links(road_fleet, road_epoch):
    fleet = road_fleet(2)
    centre = np.array([[40.0, -1.75], [50.0, -1.75]])
    ep = road_epoch(fleet, 0, centre, np.ones(2, bool))
    assert ep.network.link_is_coop.any()
    a = LocalPlaybackEngine(2, TrackerOptions(cooperative=False)).step_epoch(ep).estimate
    anchors_only = ep.network.subset_links(~ep.network.link_is_coop)
    ep2 = EpochInput(**{**ep.__dict__, "network": anchors_only,
                        "measurements": ep.measurements[~ep.network.link_is_coop],
                        "sigma_w": ep.sigma_w[~ep.network.link_is_coop]})
    b = LocalPlaybackEngine(2, TrackerOptions(cooperative=False)).step_epoch(ep2).estimate
    np.testing.assert_allclose(a, b, atol=0)
