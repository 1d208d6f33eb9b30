import numpy as np

from coordinator.playback.trajectories import highway, intersection, platoon


def _highway(rng, **kw):
    args = dict(vehicles=12, lanes=3, lane_width_m=3.5, length_m=600, duration_s=20, rate_hz=10, speed_mps=25,
                speed_spread_mps=2, lane_change_rate_hz=0.1, spread_m=200, rng=rng)
    return highway(**{**args, **kw})


def test_highway_stays_on_the_lanes_and_heads_along_the_velocity(rng):
    tr = _highway(rng)
    y = tr.centre_xy[..., 1][tr.present]
    assert y.min() >= -3.5 - 1e-9 and y.max() <= 3.5 + 1e-9
    v = np.diff(tr.centre_xy, axis=0) * 10
    both = tr.present[1:] & tr.present[:-1]
    heading = np.arctan2(v[..., 1], v[..., 0])[both]
    assert np.max(np.abs(heading - tr.yaw_rad[1:][both])) < 0.02  # finite-difference vs analytic heading
    assert np.any(np.abs(np.diff(tr.centre_xy[..., 1], axis=0))[both] > 0)  # some lane changes happen


def test_highway_vehicles_leave_at_the_end_of_the_road(rng):
    tr = _highway(rng, length_m=300)
    assert np.all(tr.centre_xy[..., 0][tr.present] <= 300)
    assert (~tr.present[-1]).any() and tr.present[0].all()


def test_highway_entry_window_staggers_entries(rng):
    tr = _highway(rng, entry_window_s=10.0)
    first = np.argmax(tr.present, axis=0)
    assert len(set(first)) > 6  # entries spread over the window
    np.testing.assert_allclose(tr.centre_xy[first, np.arange(12), 0], 0.0, atol=3.0)


def test_platoon_keeps_its_gap():
    tr = platoon(vehicles=5, gap_m=8.0, duration_s=30, rate_hz=10, speed_mps=20, speed_amplitude_mps=3,
                 vehicle_length_m=4.5)
    np.testing.assert_allclose(-np.diff(tr.centre_xy[..., 0], axis=1), 12.5, atol=1e-9)
    np.testing.assert_allclose(np.diff(tr.centre_xy[:, 0, 0]) * 10, (tr.speed_mps[1:, 0] + tr.speed_mps[:-1, 0]) / 2,
                               rtol=1e-9)


def test_intersection_nobody_crosses_the_stop_line_on_red():
    tr = intersection(vehicles_per_approach=6, duration_s=90, rate_hz=10, speed_mps=10, arm_m=60, green_s=15,
                      headway_s=3)
    t = tr.times_s
    east = np.array([i.startswith("e") for i in tr.vehicle_ids])
    front = tr.centre_xy[..., 0] + 2.25  # eastbound front bumper, stop line at x = -2
    red = (t // 15).astype(int) % 2 == 1
    crossing = (front[1:] > -2.0) & (front[:-1] <= -2.0)
    assert not np.any(crossing[red[1:]][:, east])
    assert np.all(np.nan_to_num(tr.speed_mps) <= 10 + 1e-9)
    assert np.any(tr.present[:, ~east]) and np.any(~tr.present[-1])
