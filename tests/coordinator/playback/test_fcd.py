import numpy as np
import pytest

from coordinator.playback.fcd import FcdError, read_fcd, write_fcd_csv
from coordinator.playback.trajectories import highway

LENGTHS = {"car": 4.0, "truck": 10.0}


@pytest.fixture
def fixture_xml(repo_root):
    return repo_root / "tests" / "coordinator" / "fixtures" / "fcd_small.xml"


def test_read_fcd_xml_matches_hand_computed_centres_and_yaw(fixture_xml):
    tr = read_fcd(fixture_xml, LENGTHS, default_type="car")
    assert tr.vehicle_ids == ("east", "north", "sw")
    assert tr.vehicle_types == ("car", "truck", "car")
    np.testing.assert_allclose(tr.times_s, [0.0, 0.1, 0.2], atol=1e-12)
    # east: front (100, 20), heading east (yaw 0), car 4 m -> centre 2 m behind, at (98, 20)
    np.testing.assert_allclose(tr.centre_xy[0, 0], [98.0, 20.0], atol=1e-9)
    np.testing.assert_allclose(tr.yaw_rad[0, 0], 0.0, atol=1e-12)
    # north: compass 0 = +y, yaw 90 deg; truck 10 m -> centre 5 m south of the front
    np.testing.assert_allclose(tr.centre_xy[1, 1], [50.0, 55.5], atol=1e-9)
    np.testing.assert_allclose(tr.yaw_rad[1, 1], np.pi / 2, atol=1e-12)
    # sw: compass 225 (south-west) -> yaw -135 deg; centre 2 m back along the heading (north-east)
    np.testing.assert_allclose(tr.yaw_rad[1, 2], -3 * np.pi / 4, atol=1e-12)
    np.testing.assert_allclose(tr.centre_xy[1, 2], [10.0 + np.sqrt(2), 10.0 + np.sqrt(2)], atol=1e-9)


def test_read_fcd_xml_vehicles_appear_and_disappear(fixture_xml):
    tr = read_fcd(fixture_xml, LENGTHS, default_type="car")
    assert tr.present.tolist() == [[True, True, False], [True, True, True], [False, True, True]]
    np.testing.assert_allclose(tr.speed_mps[1], [10.0, 5.0, 7.0], atol=1e-12)


def test_fcd_csv_round_trip_gives_same_trajectories(fixture_xml, tmp_path):
    tr = read_fcd(fixture_xml, LENGTHS, default_type="car")
    write_fcd_csv(tr, tmp_path / "t.csv", LENGTHS)
    back = read_fcd(tmp_path / "t.csv", LENGTHS, default_type="car")
    assert back.vehicle_ids == tr.vehicle_ids and back.vehicle_types == tr.vehicle_types
    np.testing.assert_allclose(back.times_s, tr.times_s, atol=0)
    np.testing.assert_allclose(back.centre_xy, tr.centre_xy, atol=1e-9)
    np.testing.assert_allclose(back.yaw_rad, tr.yaw_rad, atol=1e-12)


def test_fcd_csv_round_trip_of_generated_highway(tmp_path):
    tr = highway(vehicles=6, lanes=3, lane_width_m=3.5, length_m=300, duration_s=5, rate_hz=10, speed_mps=25,
                 speed_spread_mps=2, lane_change_rate_hz=0.3, entry_window_s=3.0, rng=np.random.default_rng(3))
    write_fcd_csv(tr, tmp_path / "h.csv", LENGTHS)
    back = read_fcd(tmp_path / "h.csv", LENGTHS, default_type="car")
    assert back.vehicle_ids == tr.vehicle_ids  # every vehicle appears within the first 3 s
    np.testing.assert_allclose(back.centre_xy, tr.centre_xy, atol=1e-9)
    np.testing.assert_allclose(np.cos(back.yaw_rad - tr.yaw_rad)[tr.present], 1.0, atol=1e-12)


def test_read_fcd_sumo_csv_with_empty_timestep(tmp_path):
    f = tmp_path / "sumo.csv"
    f.write_text("timestep_time;vehicle_angle;vehicle_id;vehicle_lane;vehicle_pos;vehicle_slope;vehicle_speed;"
                 "vehicle_type;vehicle_x;vehicle_y\n0.00;;;;;;;;;\n1.00;90.00;a;e_0;5.10;0.00;0.00;car;5.10;-1.60\n")
    tr = read_fcd(f, LENGTHS, default_type="car")
    np.testing.assert_allclose(tr.times_s, [0.0, 1.0], atol=0)
    assert tr.present.tolist() == [[False], [True]]
    np.testing.assert_allclose(tr.centre_xy[1, 0], [3.1, -1.6], atol=1e-9)


@pytest.mark.parametrize(
    "text, message",
    [
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="1" y="2" angle="0" type="car"/>\n', r":4: truncated"),
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="1" y="2" type="car"/>\n</timestep></fcd-export>', r":3: missing angle"),
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="one" y="2" angle="0"/>\n</timestep></fcd-export>', r":3: x is not a number"),
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="1" y="2" angle="0" type="bus"/>\n</timestep></fcd-export>', r":3: vehicle 'a' at t = 0 s has unknown vehicle type 'bus'"),
        ('<fcd-export>\n<timestep time="1"></timestep>\n<timestep time="0.5">\n</timestep></fcd-export>', r":3: time goes backwards \(0.5 s after 1 s\)"),
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="1" y="2" angle="0"/>\n<vehicle id="a" x="1" y="2" angle="0"/>\n</timestep></fcd-export>', r":4: vehicle 'a' listed twice"),
        ('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="nan" y="2" angle="0"/>\n</timestep></fcd-export>', r":3: x must be finite"),
    ],
)
def test_read_fcd_bad_input_names_file_and_line(tmp_path, text, message):
    f = tmp_path / "bad.xml"
    f.write_text(text)
    with pytest.raises(FcdError, match=message):
        read_fcd(f, LENGTHS, default_type="car")


def test_read_fcd_truncated_csv_row_names_line(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("timestep_time;vehicle_id;vehicle_x;vehicle_y;vehicle_angle\n0;a;1;2;90\n0.1;a;1\n")
    with pytest.raises(FcdError, match=r"bad.csv:3: expected 5 fields, got 3"):
        read_fcd(f, LENGTHS, default_type="car")


def _same_trajectories(a, b):
    assert a.vehicle_ids == b.vehicle_ids and a.vehicle_types == b.vehicle_types
    np.testing.assert_array_equal(a.times_s, b.times_s)
    np.testing.assert_array_equal(a.present, b.present)
    np.testing.assert_array_equal(a.centre_xy, b.centre_xy)
    np.testing.assert_array_equal(a.yaw_rad, b.yaw_rad)
    np.testing.assert_array_equal(a.speed_mps, b.speed_mps)


@pytest.fixture
def sumo_trace(repo_root):
    """The FCD trace SUMO generated from scenarios/sumo (make sumo-trace), in both of its forms."""
    return repo_root / "scenarios" / "sumo" / "highway.fcd.xml", repo_root / "scenarios" / "sumo" / "highway.fcd.csv"


SUMO_LENGTHS = {"car": 4.5, "truck": 12.0}


@pytest.mark.parametrize("which", ["fixture", "sumo"])
def test_read_fcd_sumolib_and_stdlib_give_same_trajectories(fixture_xml, sumo_trace, which):
    pytest.importorskip("sumolib")
    path, lengths = (fixture_xml, LENGTHS) if which == "fixture" else (sumo_trace[0], SUMO_LENGTHS)
    _same_trajectories(read_fcd(path, lengths, default_type="car", use_sumolib=True),
                       read_fcd(path, lengths, default_type="car", use_sumolib=False))


def test_read_fcd_sumolib_errors_still_name_the_line(tmp_path):
    pytest.importorskip("sumolib")
    bad = tmp_path / "bad.xml"
    bad.write_text('<fcd-export>\n<timestep time="0">\n<vehicle id="a" x="1" y="oops" angle="0"/>\n'
                   '</timestep>\n</fcd-export>\n')
    with pytest.raises(FcdError, match=r"bad.xml:3: y is not a number"):
        read_fcd(bad, LENGTHS, default_type="car", use_sumolib=True)


def test_sumo_trace_xml_and_csv_forms_give_same_trajectories(sumo_trace):
    xml, csv_form = (read_fcd(p, SUMO_LENGTHS, default_type="car") for p in sumo_trace)
    _same_trajectories(xml, csv_form)
    # SUMO's own output: 40 vehicles on a 1 km three-lane road, entering and leaving within 60 s
    assert len(xml.vehicle_ids) == 40 and xml.n_epochs == 600
    assert xml.present[0].sum() < 5 and xml.present.any(axis=0).all() and not xml.present[-1].all()
    lanes = np.unique(np.round(xml.centre_xy[..., 1][xml.present], 1))
    assert set(lanes.tolist()) >= {-3.5, 0.0, 3.5}
