"""Efficiency of the interior-point SPO estimator at Shen 2020's 20 dB setting (Figs. 6-7: it reaches the CRB)."""

import numpy as np
import pytest

from anchors.estimators.spo.interior_point import SpoInteriorPoint
from channel.pose.receiver import pose_gains, rotation_errors
from channel.pose.bounds import pose_crb
from coordinator.studies.reproduce.papers.shen2020 import pose_problem_at, path_poses, receiver_model


def _efficiency(r, R, trials, seed):
    """(position RMSE / CRB, orientation RMSE / CRB), both averaged over the poses as in the paper."""
    model = receiver_model()
    p = pose_problem_at(model, 20.0)
    rr, RR = np.repeat(r, trials, axis=0), np.repeat(R, trials, axis=0)
    rng = np.random.default_rng(seed)
    y = pose_gains(model, rr, RR) + p.sigma_w * rng.standard_normal((len(rr), model.n_pds, model.n_leds))
    res = SpoInteriorPoint().estimate(y, p, rng=rng)
    pos = np.sqrt(np.mean((np.linalg.norm(res.x[:, 0] - rr, axis=-1) ** 2).reshape(len(r), trials), axis=1))
    rot = np.sqrt(np.mean((rotation_errors(RR, res.extras["rotation"]) ** 2).reshape(len(r), trials), axis=1))
    crb = np.array([[b.position_m, b.orientation] for b in
                    (pose_crb(model, ri, Ri, p.sigma_w, p.observed) for ri, Ri in zip(r, R))])
    return pos.mean() / crb[:, 0].mean(), rot.mean() / crb[:, 1].mean()


def test_ipm_rmse_is_near_the_crb_at_20db_quick():
    r, R = path_poses(np.array([0.0, np.pi]))
    pos, rot = _efficiency(r, R, trials=20, seed=1)
    assert 0.75 < pos < 1.25 and 0.75 < rot < 1.25


@pytest.mark.slow
@pytest.mark.timeout(3600)  # minutes on a loaded 2-core machine
def test_ipm_rmse_is_within_125_percent_of_the_crb_over_200_trials():
    r, R = path_poses(np.linspace(0, 2 * np.pi, 8, endpoint=False) + np.pi / 8)
    pos, rot = _efficiency(r, R, trials=25, seed=2)
    assert 0.8 < pos < 1.25 and 0.8 < rot < 1.25
