import numpy as np
import pytest

from channel.vehicular.road import Anchors, street_lights
from channel.vehicular.links import epoch_network
from channel.vehicular.vehicles import Fleet, standard_vehicle


def _car(height_m=1.5):
    r = np.radians
    return standard_vehicle("car", length_m=4.5, width_m=1.8, height_m=height_m, lamp_height_m=0.7,
                            headlight_power_w=1.0, headlight_order=1.0, headlight_fov_rad=r(60),
                            taillight_power_w=1.0, taillight_order=1.0, taillight_fov_rad=r(60),
                            pd_area_m2=1e-4, pd_fov_rad=r(60), roof_pd_fov_rad=r(70))


def _no_anchors():
    return Anchors((), np.zeros((0, 3)), np.zeros((0, 3)), [], [], [])


def _v2v_pairs(net):
    """{(receiver, transmitter)} of the cooperative links."""
    coop = net.link_is_coop
    return {(net.unit_ids[r], net.unit_ids[t]) for r, t in zip(net.link_rx_unit[coop], net.link_tx_unit[coop])}


def test_vehicle_between_two_others_cuts_exactly_their_links():
    fleet = Fleet(("A", "B", "C"), (_car(),) * 3, _no_anchors())
    yaw = np.zeros(3)
    line = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])  # A behind B behind C, one lane
    net, blocked = epoch_network(fleet, line, yaw, range_m=40)
    # neighbours hear each other (front PD <- taillights ahead, rear PD <- headlights behind);
    # A and C would too, but B's box is in the way
    assert _v2v_pairs(net) == {("A", "B"), ("B", "A"), ("B", "C"), ("C", "B")}
    # A's front PD <- C's two taillights and C's rear PD <- A's two headlights, nothing else
    assert blocked == 4
    open_net, _ = epoch_network(fleet, line, yaw, range_m=40, blocking=False)
    cut = set(open_net.link_names()) - set(net.link_names())
    assert cut == {"A.front<-C.tail_l", "A.front<-C.tail_r", "C.rear<-A.head_l", "C.rear<-A.head_r"}
    without_b = np.array([[0.0, 0.0], [np.nan, np.nan], [20.0, 0.0]])
    net, blocked = epoch_network(fleet, without_b, yaw, range_m=40)
    assert _v2v_pairs(net) == {("A", "C"), ("C", "A")} and blocked == 0
    net, blocked = epoch_network(fleet, line, yaw, range_m=40, blocking=False)
    assert {("A", "C"), ("C", "A")} <= _v2v_pairs(net) and blocked == 0


def test_vehicle_in_next_lane_does_not_block():
    fleet = Fleet(("A", "B", "C"), (_car(),) * 3, _no_anchors())
    pos = np.array([[0.0, 0.0], [10.0, 3.5], [20.0, 0.0]])
    net, blocked = epoch_network(fleet, pos, np.zeros(3), range_m=40)
    assert {("A", "C"), ("C", "A")} <= _v2v_pairs(net)


def test_tall_truck_blocks_street_light_but_car_does_not():
    lights = street_lights(length_m=0.0, spacing_m=10.0, height_m=8.0, road_half_width_m=5.25, power_w=20.0,
                           order=1.0, fov_rad=np.radians(80), sides="left")  # one light at (0, 6.25, 8)
    truck = standard_vehicle("truck", length_m=12.0, width_m=2.5, height_m=4.0, lamp_height_m=0.9,
                             headlight_power_w=1, headlight_order=1, headlight_fov_rad=1, taillight_power_w=1,
                             taillight_order=1, taillight_fov_rad=1, pd_area_m2=1e-4, pd_fov_rad=1,
                             roof_pd_fov_rad=np.radians(80))
    # a car at y = -1.75 in the right lane, the light up-left; a vehicle at y = 1.75 between them
    for between, expect in ((_car(), True), (truck, False)):
        fleet = Fleet(("car", "mid"), (_car(), between), lights)
        net, _ = epoch_network(fleet, np.array([[0.0, -3.5], [0.0, 0.0]]), np.zeros(2), range_m=40)
        hears = ((net.link_rx_unit == 0) & ~net.link_is_coop).any()
        assert hears == expect


def test_epoch_network_turns_mounts_with_heading():
    fleet = Fleet(("A",), (_car(),), _no_anchors())
    net, _ = epoch_network(fleet, np.array([[5.0, 5.0]]), np.array([np.pi / 2]), range_m=40)
    front = net.pd_ids.index("front")
    np.testing.assert_allclose(net.pd_offset[front], [0.0, 2.25, 0.7], atol=1e-12)
    np.testing.assert_allclose(net.pd_normal[front], [0.0, 1.0, 0.0], atol=1e-12)
    head_l = net.emitter_ids.index("A.head_l")
    np.testing.assert_allclose(net.emitter_offset[head_l], [-0.7, 2.25, 0.7], atol=1e-12)


def test_epoch_network_range_and_absent_vehicles():
    fleet = Fleet(("A", "B"), (_car(),) * 2, _no_anchors())
    far, _ = epoch_network(fleet, np.array([[0.0, 0.0], [50.0, 0.0]]), np.zeros(2), range_m=40)
    assert far.n_links == 0
    gone, _ = epoch_network(fleet, np.array([[0.0, 0.0], [np.nan, np.nan]]), np.zeros(2), range_m=40)
    assert gone.n_links == 0


@pytest.mark.parametrize("tilt_deg", [0.0, 20.0])
def test_street_lights_rows_and_tilt(tilt_deg):
    a = street_lights(length_m=100.0, spacing_m=25.0, height_m=8.0, road_half_width_m=5.0, setback_m=1.0,
                      tilt_rad=np.radians(tilt_deg), power_w=20.0, order=1.0, fov_rad=1.0, stagger_m=12.5)
    left, right = a.position[a.position[:, 1] > 0], a.position[a.position[:, 1] < 0]
    np.testing.assert_allclose(left[:, 0], [0, 25, 50, 75, 100], atol=1e-12)
    np.testing.assert_allclose(right[:, 0], [12.5, 37.5, 62.5, 87.5], atol=1e-12)
    np.testing.assert_allclose(np.abs(a.position[:, 1]), 6.0, atol=1e-12)
    # tilted towards the road centre line: left lamps lean to -y, right lamps to +y
    t = np.radians(tilt_deg)
    np.testing.assert_allclose(a.normal[a.position[:, 1] > 0], np.tile([0, -np.sin(t), -np.cos(t)], (5, 1)), atol=1e-12)
    np.testing.assert_allclose(a.normal[a.position[:, 1] < 0], np.tile([0, np.sin(t), -np.cos(t)], (4, 1)), atol=1e-12)


def test_epoch_network_blocking_matches_brute_force_slab_test(rng):
    from channel.vehicular.blocking import segments_hit_boxes

    lights = street_lights(length_m=200.0, spacing_m=20.0, height_m=8.0, road_half_width_m=5.25, power_w=20.0,
                           order=1.0, fov_rad=np.radians(80))
    n = 30
    types = tuple(_car(height_m=h) for h in rng.choice([1.5, 3.8], n))
    fleet = Fleet(tuple(f"V{j}" for j in range(n)), types, lights)
    centre = np.c_[rng.uniform(0, 200, n), rng.choice([-3.5, 0.0, 3.5], n)]
    yaw = rng.normal(0, 0.1, n)
    open_net, _ = epoch_network(fleet, centre, yaw, range_m=40, blocking=False)
    net, blocked = epoch_network(fleet, centre, yaw, range_m=40)
    x = fleet.positions(centre)
    start = open_net.emitter_positions(x)[open_net.link_emitter]
    end = open_net.pd_positions(x)[open_net.link_pd]
    hit = segments_hit_boxes(start, end, np.c_[centre, fleet.half_size[:, 2]], fleet.half_size, yaw)
    ends = np.zeros_like(hit)
    ends[np.arange(len(hit)), open_net.link_rx_unit] = True
    coop = open_net.link_is_coop
    ends[np.flatnonzero(coop), open_net.link_tx_unit[coop]] = True
    cut = np.any(hit & ~ends, axis=1)
    assert blocked == cut.sum() > 0
    assert set(net.link_names()) == {name for name, c in zip(open_net.link_names(), cut) if not c}
