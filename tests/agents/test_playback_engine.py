import numpy as np

from agents.playback_engine import EpochInput, LocalPlaybackEngine, TrackerOptions
from channel.links import link_gains
from channel.road import street_lights
from channel.vehicle_links import epoch_network
from channel.vehicles import Fleet, standard_vehicle


def _fleet(n):
    r = np.radians
    car = standard_vehicle("car", length_m=4.5, width_m=1.8, height_m=1.5, lamp_height_m=0.7, headlight_power_w=1,
                           headlight_order=1, headlight_fov_rad=r(60), taillight_power_w=1, taillight_order=1,
                           taillight_fov_rad=r(60), pd_area_m2=1e-4, pd_fov_rad=r(60), roof_pd_fov_rad=r(70))
    lights = street_lights(length_m=200, spacing_m=25, height_m=8, road_half_width_m=5.25, power_w=20, order=1,
                           fov_rad=r(80))
    return Fleet(tuple(f"V{j}" for j in range(n)), (car,) * n, lights)


def _epoch(fleet, k, centre, present, speed=None, heading=None, dt=0.1):
    net, _ = epoch_network(fleet, np.where(present[:, None], centre, np.nan), np.zeros(len(centre)), range_m=40)
    truth = fleet.positions(np.where(present[:, None], centre, 0.0))
    n = len(centre)
    return EpochInput(epoch=k, time_s=k * dt, dt_s=dt, network=net, measurements=link_gains(net, truth),
                      present=present, speed_mps=np.zeros(n) if speed is None else speed,
                      heading_rad=np.zeros(n) if heading is None else heading)


def test_local_engine_noiseless_tracking_converges_to_truth():
    fleet = _fleet(3)
    centre = np.array([[40.0, -1.75], [52.0, -1.75], [47.0, 1.75]])
    engine = LocalPlaybackEngine(3, TrackerOptions(iterations=20, first_iterations=400))
    present = np.ones(3, bool)
    out = engine.step_epoch(_epoch(fleet, 0, centre, present))
    for k in range(1, 30):  # drive at 20 m/s along +x with exact odometry
        centre = centre + [2.0, 0.0]
        out = engine.step_epoch(_epoch(fleet, k, centre, present, speed=np.full(3, 20.0)))
    np.testing.assert_allclose(out.estimate, centre, atol=0.05)


def test_local_engine_starts_and_stops_agents_with_the_trace():
    fleet = _fleet(2)
    centre = np.array([[40.0, -1.75], [60.0, 1.75]])
    engine = LocalPlaybackEngine(2, TrackerOptions())
    out = engine.step_epoch(_epoch(fleet, 0, centre, np.array([True, False])))
    assert out.started.tolist() == [0] and out.stopped.tolist() == []
    assert np.all(np.isfinite(out.estimate[0])) and np.all(np.isnan(out.estimate[1]))
    out = engine.step_epoch(_epoch(fleet, 1, centre, np.array([False, True])))
    assert out.started.tolist() == [1] and out.stopped.tolist() == [0]
    assert np.all(np.isnan(out.estimate[0])) and np.all(np.isfinite(out.estimate[1]))


def test_local_engine_vehicle_without_anchor_has_no_estimate():
    fleet = _fleet(1)
    out = LocalPlaybackEngine(1, TrackerOptions()).step_epoch(_epoch(fleet, 0, np.array([[900.0, 0.0]]), np.ones(1, bool)))
    assert out.iterations == 0 and np.all(np.isnan(out.estimate))


def test_local_engine_non_cooperative_ignores_v2v_links():
    fleet = _fleet(2)
    centre = np.array([[40.0, -1.75], [50.0, -1.75]])
    ep = _epoch(fleet, 0, centre, np.ones(2, bool))
    assert ep.network.link_is_coop.any()
    a = LocalPlaybackEngine(2, TrackerOptions(cooperative=False)).step_epoch(ep).estimate
    anchors_only = ep.network.subset_links(~ep.network.link_is_coop)
    ep2 = EpochInput(**{**ep.__dict__, "network": anchors_only,
                        "measurements": ep.measurements[~ep.network.link_is_coop]})
    b = LocalPlaybackEngine(2, TrackerOptions(cooperative=False)).step_epoch(ep2).estimate
    np.testing.assert_allclose(a, b, atol=0)
