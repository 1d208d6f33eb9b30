"""The pose model h(r, R) of Shen 2020 and its left-perturbation Jacobian (eqs. 6, 12, 14)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from channel.finite_differences import central_differences, relative_jacobian_error
from channel.lambertian import los_gain
from channel.pose.receiver import pose_gains, pose_jacobian, retract, rotation_errors


def _random_poses(rng, n):
    r = np.column_stack([rng.uniform(1.5, 6.5, n), rng.uniform(1.5, 4.5, n), rng.uniform(0.5, 2.0, n)])
    R = Rotation.from_rotvec(rng.normal(scale=0.4, size=(n, 3))).as_matrix()
    return r, R


def test_pose_jacobian_matches_central_differences(shen_setup, rng):
    model = shen_setup.problem.model
    r, R = _random_poses(rng, 6)
    _, jac = pose_jacobian(model, r, R)

    def perturbed(d):  # h(r + d_r, exp(d_R^) R): the left perturbation of eq. 12
        return pose_gains(model, *retract(r, R, np.broadcast_to(d, (6, 6))))

    assert central_differences(perturbed, 6)[1].sum() > 100  # enough links away from a FOV edge
    assert relative_jacobian_error(jac, perturbed) < 1e-6


def test_pose_gains_match_thesis_los_gain_for_world_pds(shen_setup, rng):
    model = shen_setup.problem.model
    r, R = _random_poses(rng, 3)
    h = pose_gains(model, r, R)
    pd_world = r[:, None] + np.einsum("tab,pb->tpa", R, model.pd_offset)
    n_world = np.einsum("tab,pb->tpa", R, model.pd_normal)
    d = pd_world[:, :, None] - model.led_position
    ref = los_gain(d, model.led_normal, n_world[:, :, None], model.led_order, model.led_power_w,
                   model.pd_area_m2[:, None])
    cos_theta = -np.einsum("tpli,tpi->tpl", d, n_world) / np.linalg.norm(d, axis=-1)
    in_fov = cos_theta >= model.pd_cos_fov[:, None]
    assert_allclose(h, np.where(in_fov, ref, 0.0), rtol=1e-12, atol=0)


def test_pose_gains_are_zero_for_a_pd_facing_away(shen_setup):
    model = shen_setup.problem.model
    upside_down = np.diag([1.0, -1.0, -1.0])
    h = pose_gains(model, np.array([4.0, 3.0, 1.5]), upside_down)
    assert np.all(h[6] == 0.0) and np.any(h[:6] > 0)  # the central PD looks at the floor


def test_rotation_errors_recover_the_angle_of_a_known_rotation(rng):
    R = Rotation.random(5, random_state=1).as_matrix()
    angles = rng.uniform(0.0, np.pi - 1e-3, 5)
    axes = rng.normal(size=(5, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    R_est = Rotation.from_rotvec(axes * angles[:, None]).as_matrix() @ R
    assert_allclose(rotation_errors(R, R_est), angles, atol=1e-9)


@pytest.mark.parametrize("cap", [np.pi])
def test_retract_composes_on_the_left(rng, cap):
    r, R = np.zeros((1, 3)), Rotation.random(1, random_state=2).as_matrix()
    w = np.array([[0.0, 0.0, 0.0, 0.1, -0.2, 0.3]])
    _, R2 = retract(r, R, w)
    assert_allclose(R2, Rotation.from_rotvec(w[:, 3:]).as_matrix() @ R, atol=1e-14)
