"""The closed-form DLT of Shen 2020 (Sec. IV, eqs. 30-33): exact from exact ceiling points."""

from dataclasses import replace

import numpy as np
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from anchors.estimators.base import Status
from anchors.estimators.spo.dlt import SpoDlt, dlt_pose
from channel.pose.receiver import pose_gains


def _exact_ceiling_points(model, r, R, ceiling):
    n = np.einsum("tab,pb->tpa", R, model.pd_normal)
    t = (ceiling - r[:, None, 2]) / n[..., 2]
    return r[:, None, :2] + t[..., None] * n[..., :2]


def test_dlt_returns_the_exact_pose_from_exact_ceiling_points(shen_setup, rng):
    model = shen_setup.problem.model
    n = 8
    r = np.column_stack([rng.uniform(1, 7, n), rng.uniform(1, 5, n), rng.uniform(0.3, 2.5, n)])
    R = Rotation.from_rotvec(np.column_stack([rng.normal(0, 0.2, (n, 2)), rng.uniform(-np.pi, np.pi, n)])).as_matrix()
    q = model.pd_normal / model.pd_normal[:, 2:]
    r_hat, R_hat, ok = dlt_pose(q, _exact_ceiling_points(model, r, R, 3.0), np.ones((n, 7), bool), 3.0)
    assert ok.all()
    assert_allclose(r_hat, r, atol=1e-10)
    assert_allclose(R_hat, R, atol=1e-10)


def test_dlt_keeps_the_solution_below_the_ceiling(shen_setup):
    model = shen_setup.problem.model
    r, R = np.array([[4.0, 3.0, 1.0]]), np.eye(3)[None]
    q = model.pd_normal / model.pd_normal[:, 2:]
    qc = _exact_ceiling_points(model, r, R, 3.0)
    # the m -> -m candidate is the mirror z' = 2 b3 - z = 5 m; the one below the ceiling is kept
    r_hat, _, ok = dlt_pose(q, qc, np.ones((1, 7), bool), 3.0)
    assert ok[0] and r_hat[0, 2] <= 3.0
    assert_allclose(r_hat[0], r[0], atol=1e-10)


def test_dlt_is_coarse_but_finite_on_noiseless_rss(shen_setup):
    p = shen_setup.problem
    y = pose_gains(p.model, shen_setup.r_true, shen_setup.R_true)[None]
    res = SpoDlt().estimate(y, p, rng=np.random.default_rng(0))
    assert res.status[0] == Status.SOLVED
    assert np.linalg.norm(res.x[0, 0] - shen_setup.r_true) < 0.6  # reference prototype: 0.35-2.6 m along the path


def test_dlt_flags_parallel_pd_normals(shen_setup):
    p = shen_setup.problem
    flat = replace(p.model, pd_normal=np.tile([0.0, 0.0, 1.0], (7, 1)))  # coplanar, all facing up
    problem = replace(p, model=flat)
    y = pose_gains(flat, shen_setup.r_true, np.eye(3))[None]
    res = SpoDlt().estimate(y, problem, rng=np.random.default_rng(0))
    assert res.status[0] == Status.DEGENERATE
    assert_allclose(res.x[0, 0], p.room / 2)


def test_dlt_flags_leds_off_a_single_ceiling(shen_setup):
    p = shen_setup.problem
    pos = p.model.led_position.copy()
    pos[0, 2] = 2.5
    problem = replace(p, model=replace(p.model, led_position=pos))
    y = pose_gains(problem.model, shen_setup.r_true, shen_setup.R_true)[None]
    assert SpoDlt().estimate(y, problem, rng=np.random.default_rng(0)).status[0] == Status.DEGENERATE
