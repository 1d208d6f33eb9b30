"""Specification of the gradient projector G_f^lambda (eqs. 5.40-5.41) and of Alg. 2 (eqs. 5.42-5.44)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from agents.projector import project_halfspaces, projection_direction
from agents.sets import build_sets
from channel.links import link_gains

BATCH = (10, 3, 7)


@pytest.mark.parametrize("dim", [2, 3])
def test_projection_direction_full_step_reaches_zero_level_of_linear_function(rng, dim):
    # f(x) = a.x - b is its own linearisation, so G^1_f(x) = x - f a / ||a||^2 lands on f = 0.
    a = rng.standard_normal((*BATCH, dim))
    x = rng.uniform(-5, 5, (*BATCH, dim))
    b = np.einsum("...i,...i->...", a, x) - rng.uniform(0.1, 3.0, BATCH)  # f(x) in [0.1, 3]
    f = np.einsum("...i,...i->...", a, x) - b
    direction = projection_direction(f, a, np.ones(BATCH, bool))
    x_new = x - 1.0 * direction
    assert_allclose(np.einsum("...i,...i->...", a, x_new) - b, 0.0, rtol=0, atol=1e-12 * np.abs(b).max())
    # and it moves along the gradient
    cos = np.einsum("...i,...i->...", direction, a) / (np.linalg.norm(direction, axis=-1) * np.linalg.norm(a, axis=-1))
    assert_allclose(cos, 1.0, rtol=0, atol=1e-12)


def test_projection_direction_half_step_halves_linear_function(rng):
    a = rng.standard_normal((50, 2))
    f = rng.uniform(0.1, 3.0, 50)
    x_new_f = f - np.einsum("ni,ni->n", a, 0.5 * projection_direction(f, a, np.ones(50, bool)))
    assert_allclose(x_new_f, 0.5 * f, rtol=1e-12)


def test_projection_direction_is_identity_outside_omega_and_for_nonpositive_f(rng):
    grad = rng.standard_normal((*BATCH, 2))
    g = rng.uniform(-1.0, 1.0, BATCH)
    active = rng.random(BATCH) < 0.5
    direction = projection_direction(g, grad, active)
    moves = active & (g > 0)
    assert_array_equal(direction[~moves], 0.0)
    assert np.all(np.linalg.norm(direction[moves], axis=-1) > 0)
    # g = 0 exactly: already on the set boundary, no move
    assert_array_equal(projection_direction(np.zeros(3), np.ones((3, 2)), np.ones(3, bool)), 0.0)


def test_projection_direction_zero_gradient_gives_zero_direction_not_nan():
    g = np.array([1.0, 0.5, -0.2])
    grad = np.zeros((3, 2))
    with np.errstate(all="raise"):  # no 0/0 anywhere, not even in a masked-out branch
        direction = projection_direction(g, grad, np.ones(3, bool))
    assert_array_equal(direction, 0.0)


def _halfspaces(rng, trials, n_halfspaces, centre):
    """Random 2-D halfspaces a.z <= b that all contain ``centre`` (trials, 2) with a margin.

    The normals are well separated: 2 halfspaces 30-150 degrees apart, 3 halfspaces 120 +- 15
    degrees apart. Cyclic projections converge at the rate cos^2(angle) per sweep, so 100
    sweeps reduce the distance by at least 0.75^100 ~ 3e-13. (Nearly opposite normals, i.e. a
    wedge only a few degrees wide, converge much more slowly: with unrestricted random normals
    we measured points left 0.77 m outside after vlpnet's choice of at most 100 sweeps.)
    """
    base = rng.uniform(0, 2 * np.pi, (trials, 1))
    if n_halfspaces == 2:
        sep = rng.uniform(np.pi / 6, 5 * np.pi / 6, (trials, 1)) * rng.choice([-1, 1], (trials, 1))
        angles = np.concatenate([base, base + sep], axis=1)
    else:
        angles = base + np.arange(3) * 2 * np.pi / 3 + rng.uniform(-np.pi / 12, np.pi / 12, (trials, 3))
    a = np.stack([np.cos(angles), np.sin(angles)], axis=-1) * rng.uniform(0.5, 2.0, (trials, n_halfspaces, 1))
    b = np.einsum("tfi,ti->tf", a, centre) + rng.uniform(0.0, 1.0, (trials, n_halfspaces))
    return a, b


@pytest.mark.parametrize("n_halfspaces", [2, 3])
def test_project_halfspaces_lands_in_the_intersection(rng, n_halfspaces):
    # Rows play the role of units (each row has its own halfspaces); 40 rows, 5 trials each.
    rows = 40
    a, b = _halfspaces(rng, rows, n_halfspaces, rng.uniform(-1, 1, (rows, 2)))
    z = rng.uniform(-20, 20, (5, rows, 2))
    outside = np.any(np.einsum("trd,rfd->trf", z, a) > b, axis=-1)
    assert outside.mean() > 0.5  # most starting points need projecting
    z_new = project_halfspaces(z, a, b)
    distance_outside = (np.einsum("trd,rfd->trf", z_new, a) - b) / np.linalg.norm(a, axis=-1)
    # The sweeps stop once a whole sweep moves less than 1e-6 m (tol = 1e-12 squared); with a
    # contraction <= 0.75 per sweep what is left is <= 1e-6 * 0.75 / 0.25 = 3e-6 m.
    assert np.max(distance_outside) <= 1e-5
    assert np.all(np.isfinite(z_new))


@pytest.mark.parametrize("n_halfspaces", [2, 3])
def test_project_halfspaces_leaves_interior_points_untouched(rng, n_halfspaces):
    rows = 40
    centre = rng.uniform(-1, 1, (rows, 2))
    a, b = _halfspaces(rng, rows, n_halfspaces, centre)
    z = np.broadcast_to(centre, (5, rows, 2)).copy()  # inside by construction
    z_out = rng.uniform(-20, 20, (1, rows, 2))
    mixed = np.concatenate([z, z_out], axis=0)
    result = project_halfspaces(mixed, a, b)
    assert_array_equal(result[:5], z)  # exactly unchanged, not just close
    inside = np.all(np.einsum("trd,rfd->trf", z_out, a) <= b, axis=-1)
    assert_array_equal(result[5][inside[0]], z_out[0][inside[0]])


def test_project_halfspaces_single_halfspace_is_the_euclidean_projection(rng):
    # P_H(z) = z - max(0, a.z - b) a / ||a||^2 (eq. 5.44): exact after one step
    a = rng.standard_normal((30, 1, 2))
    b = rng.standard_normal((30, 1))
    z = rng.uniform(-5, 5, (4, 30, 2))
    excess = np.einsum("trd,rd->tr", z, a[:, 0]) - b[:, 0]
    expected = z - (np.maximum(excess, 0) / np.sum(a[:, 0] ** 2, axis=-1))[..., None] * a[:, 0]
    assert_allclose(project_halfspaces(z, a, b), expected, rtol=0, atol=1e-12)


def test_project_halfspaces_ignores_missing_halfspaces(rng):
    # b = inf (or a = 0) marks padding: no constraint at all
    a = np.array([[[1.0, 0.0], [0.0, 0.0]]])
    b = np.array([[0.0, -1.0]])  # the second entry has a = 0: no halfspace
    a_inf = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    b_inf = np.array([[0.0, np.inf]])
    z = np.array([[[-1.0, 5.0]], [[2.0, 5.0]]])
    assert_allclose(project_halfspaces(z, a, b), [[[-1.0, 5.0]], [[0.0, 5.0]]], rtol=0, atol=1e-15)
    assert_allclose(project_halfspaces(z, a_inf, b_inf), [[[-1.0, 5.0]], [[0.0, 5.0]]], rtol=0, atol=1e-15)


def test_project_halfspaces_thesis_gamma_covers_room_except_one_corner(thesis_network, truth):
    # Thesis Sec. 5.5 network: Gamma_1 is the whole room; Gamma_2 covers 99.5% of it, only the
    # corner near (10, 10) is cut off, by the LED 3 halfspace. Measured fraction on a 401^2 grid: 0.99548.
    net = thesis_network()
    sets = build_sets(net, link_gains(net, truth)[None], heights=truth[:, 2])
    xs = np.linspace(0, 10, 401)
    grid = np.stack(np.meshgrid(xs, xs), axis=-1).reshape(1, -1, 2)
    for j, expected in ((0, 1.0), (1, 0.9955)):
        pts = np.swapaxes(grid, 0, 1)  # (points as trials, 1 row, 2)
        a, b = sets.hs_a[[j]], sets.hs_b[[j]]
        projected = project_halfspaces(pts, a, b)
        moved = np.any(projected != pts, axis=(1, 2))
        assert (1 - moved.mean()) == pytest.approx(expected, abs=1e-3)
        assert np.max(np.einsum("trd,rfd->trf", projected, a) - np.where(np.isfinite(b), b, np.inf)) <= 1e-9
    assert np.all(project_halfspaces(np.array([[[10.0, 10.0]]]), sets.hs_a[[1]], sets.hs_b[[1]]) != 10.0)
    led3 = int(np.flatnonzero(sets.link[1] == 4)[0])  # link 4: L3 -> V2 PD 1
    assert sets.hs_a[1, led3] @ [10.0, 10.0] > sets.hs_b[1, led3]
    # the truth is inside both units' Gamma_j
    for j in range(2):
        assert_array_equal(project_halfspaces(truth[None, [j], :2], sets.hs_a[[j]], sets.hs_b[[j]]), truth[None, [j], :2])
