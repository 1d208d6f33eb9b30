"""CRBs of the pose problems (Shen 2020 eqs. 25-29, Zhou 2018 Prop. 1)."""

import numpy as np
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from channel.finite_differences import central_differences
from channel.pose.pointing import pointing_gains, pointing_jacobian
from channel.pose.bounds import pointing_crb, pose_crb


def test_pose_crb_scales_with_sigma(shen_setup):
    p = shen_setup.problem
    a = pose_crb(p.model, shen_setup.r_true, shen_setup.R_true, p.sigma_w, p.observed)
    b = pose_crb(p.model, shen_setup.r_true, shen_setup.R_true, np.sqrt(10) * p.sigma_w, p.observed)
    assert_allclose([b.position_m, b.orientation], np.sqrt(10) * np.array([a.position_m, a.orientation]), rtol=1e-10)


def test_pose_crb_blocks_equal_schur_complements(shen_setup):
    p = shen_setup.problem
    bound = pose_crb(p.model, shen_setup.r_true, shen_setup.R_true, p.sigma_w, p.observed)
    J = bound.fisher
    Jrr, Jru, Juu = J[:3, :3], J[:3, 3:], J[3:, 3:]
    crb_r = np.linalg.inv(Jrr - Jru @ np.linalg.solve(Juu, Jru.T))  # eq. 27
    crb_u = np.linalg.inv(Juu - Jru.T @ np.linalg.solve(Jrr, Jru))  # eq. 28
    assert_allclose(bound.position_m, np.sqrt(np.trace(crb_r)), rtol=1e-8)
    assert_allclose(bound.orientation, np.sqrt(np.trace(crb_u)), rtol=1e-8)


def test_pose_crb_at_the_path_start_is_near_the_prototype_path_mean(shen_setup):
    # reference prototype: path-mean 0.123 m / 9.25 deg at 20 dB; the path start is a mid value
    p = shen_setup.problem
    bound = pose_crb(p.model, shen_setup.r_true, shen_setup.R_true, p.sigma_w, p.observed)
    assert 0.05 < bound.position_m < 0.2
    assert 5 < np.degrees(bound.orientation) < 13


def test_pose_crb_is_infinite_when_no_link_is_observed(shen_setup):
    p = shen_setup.problem
    bound = pose_crb(p.model, shen_setup.r_true, shen_setup.R_true, p.sigma_w, np.zeros_like(p.observed))
    assert bound.position_m == np.inf and bound.orientation == np.inf


def test_pointing_fisher_has_rank_five_with_null_vector_u(zhou_setup):
    p = zhou_setup.problem
    u = zhou_setup.R_true[:, 2]
    bound = pointing_crb(p.model, zhou_setup.r_true, u, p.sigma_w, p.observed)
    eig, vec = np.linalg.eigh(bound.fisher)
    assert eig[0] < 1e-10 * eig[-1] < eig[1]
    assert_allclose(np.abs(vec[3:, 0]), np.abs(u), atol=1e-8)


def test_pointing_fisher_equals_finite_difference_jtwj(zhou_setup, rng):
    p = zhou_setup.problem
    x, u = np.array([3.0, 5.0, 1.2]), Rotation.from_rotvec([0.3, -0.2, 0]).apply([0, 0, 1.0])
    observed = pointing_jacobian(p.model, x, u)[0] > 0
    bound = pointing_crb(p.model, x, u, p.sigma_w, observed)
    G = central_differences(lambda d: pointing_gains(p.model, x + d[:3], u + d[3:]), 6)[0][observed]
    assert_allclose(bound.fisher, G.T @ G / p.sigma_w**2, rtol=1e-6, atol=1e-6 * np.abs(bound.fisher).max())


def test_pointing_crb_scales_as_distance_powers(zhou_setup):
    # Zhou 2018 Thms. 3-4: scaling every LED-UE vector by c multiplies tr B_x by c^6 and tr B_u by c^4
    from dataclasses import replace

    p = zhou_setup.problem
    x, u = np.array([4.5, 4.5, 1.0]), np.array([0.0, 0.0, 1.0])
    model2 = replace(p.model, led_position=x + 2.0 * (p.model.led_position - x))
    a = pointing_crb(p.model, x, u, p.sigma_w, p.observed)
    b = pointing_crb(model2, x, u, p.sigma_w, p.observed)
    assert_allclose(b.position_m**2 / a.position_m**2, 64.0, rtol=1e-9)
    assert_allclose(b.orientation**2 / a.orientation**2, 16.0, rtol=1e-9)
