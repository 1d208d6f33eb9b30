"""Unit orientations in scenario files: body-frame hardware, rejected non-rotations, [locate], SNR noise."""

import copy
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import scenario_from_dict


@pytest.fixture
def raw(repo_root):
    with open(repo_root / "scenarios" / "keskin2018.toml", "rb") as f:
        return tomllib.load(f)


def _with_orientation(raw, orientation):
    data = copy.deepcopy(raw)
    data["units"][0]["orientation"] = orientation
    return data


def test_no_orientation_keeps_the_world_frame(raw):
    net = scenario_from_dict(raw).network()
    pd0 = raw["units"][0]["pds"][0]
    assert_allclose(net.pd_offset[0], pd0["offset"])
    assert_allclose(net.pd_normal[0], np.asarray(pd0["normal"]) / np.linalg.norm(pd0["normal"]))


@pytest.mark.parametrize("orientation", [{"rotvec_deg": [0.0, 0.0, 90.0]}, {"euler_deg": [0.0, 0.0, 90.0]},
                                         {"quaternion": [0.0, 0.0, 2**-0.5, 2**-0.5]}])
def test_orientation_rotates_body_frame_hardware_into_the_world(raw, orientation):
    data = _with_orientation(raw, orientation)
    data["units"][0]["pds"][0]["offset"] = [0.1, 0.0, 0.0]
    for unit in data["units"]:  # links from the FOVs: the rotated unit's listed links may be dark
        for pd in unit["pds"]:
            pd.pop("hears", None)
    net = scenario_from_dict(data).network()
    assert_allclose(net.pd_offset[0], [0.0, 0.1, 0.0], atol=1e-12)  # body x -> world y


@pytest.mark.parametrize("orientation, problem", [
    ({"quaternion": [0.0, 0.0, 0.0, 2.0]}, "quaternion must have norm 1"),
    ({"rotvec_deg": [0.0, float("nan"), 0.0]}, "finite"),
    ({"rotvec_deg": [0.0, 0.0, 1.0], "quaternion": [0, 0, 0, 1.0]}, "exactly one"),
    ({}, "exactly one"),
    ({"euler_deg": [1.0, 2.0, 3.0], "euler_seq": "xyq"}, "pattern|letters"),
])
def test_orientation_that_is_not_a_rotation_is_rejected(raw, orientation, problem):
    with pytest.raises(ScenarioError, match=r"units\[0\]\.orientation") as exc:
        scenario_from_dict(_with_orientation(raw, orientation), source="s.toml")
    assert str(exc.value).startswith("s.toml: ")
    assert __import__("re").search(problem, str(exc.value))


def test_locate_section_rejects_an_unknown_estimator(raw):
    data = copy.deepcopy(raw)
    data["locate"] = {"estimator": "magic"}
    with pytest.raises(ScenarioError, match="locate.estimator"):
        scenario_from_dict(data)


def test_snr_noise_sets_sigma_from_the_nominal_reference(raw):
    data = copy.deepcopy(raw)
    data["noise"] = {"model": "snr", "snr_db": 20.0, "reference_w": 1.25e-5}
    noise = scenario_from_dict(data).noise_model()
    assert_allclose(noise.sigma_w(np.ones(3)), 1.25e-6, rtol=1e-12)  # Shen 2020's SNR definition at 20 dB


def test_snr_noise_without_reference_follows_the_mean_power(raw):
    data = copy.deepcopy(raw)
    data["noise"] = {"model": "snr", "snr_db": 20.0}
    noise = scenario_from_dict(data).noise_model()
    alpha = np.array([0.0, 3.0, 4.0])
    assert_allclose(noise.sigma_w(alpha), np.sqrt(12.5 / 100.0), rtol=1e-12)  # mean of lit alpha^2 / gamma
