"""Degenerate geometry gives a flagged, finite result from every estimator, never NaN or a trace."""

from dataclasses import replace

import numpy as np
import pytest

from anchors.estimators.base import Status
from anchors.estimators.registry import POINTING_MODEL, POSE_ESTIMATORS
from channel.pose.receiver import pose_gains

FAST = {"pass": {"iterations": 5}, "pso": {"iterations": 5}, "sa": {"iterations": 5}, "grid": {"n_xy": 4, "n_z": 2, "n_u": 4},
        "spo-ipm": {"max_outer": 3, "max_inner": 5}}


def _setup(name, shen_setup, zhou_setup):
    return zhou_setup if name in POINTING_MODEL or name in ("newton", "trilateration") else shen_setup


@pytest.mark.parametrize("name", sorted(POSE_ESTIMATORS))
def test_estimator_flags_all_links_outside_the_fov(name, shen_setup, zhou_setup):
    setup = _setup(name, shen_setup, zhou_setup)
    y = np.zeros((2, *setup.problem.observed.shape))  # nothing lit: the receiver faces the floor
    res = POSE_ESTIMATORS[name](**FAST.get(name, {})).estimate(y, setup.problem, rng=np.random.default_rng(0))
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.extras["rotation"]))
    assert np.all(res.status == Status.DEGENERATE)


@pytest.mark.parametrize("name", sorted(POSE_ESTIMATORS))
def test_estimator_flags_fewer_lit_links_than_unknowns(name, shen_setup, zhou_setup):
    setup = _setup(name, shen_setup, zhou_setup)
    p = setup.problem
    h = pose_gains(p.model, setup.r_true, setup.R_true)
    keep = np.zeros_like(p.observed)
    keep.flat[np.argsort(h.ravel())[-2:]] = True  # only the two strongest links are measured
    problem = replace(p, observed=keep)
    res = POSE_ESTIMATORS[name](**FAST.get(name, {})).estimate((h * keep)[None], problem, rng=np.random.default_rng(0))
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.cost))
    assert res.status[0] == Status.DEGENERATE
