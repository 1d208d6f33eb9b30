"""Specification of Alg. 3, the Armijo-like step-size rule (thesis eqs. 5.53, 5.58).

J({f_i}, lambda, beta, xi, x) = lambda xi^m with m >= 0 the smallest integer such that
f_i(G_{f_i}^{lambda xi^m}(x)) <= f_i(x) (1 - beta lambda xi^m) for every active f_i, each f_i
with its own projector step. The functions here are built by hand so each outcome is known.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from agents.algorithms.armijo import MAX_BACKTRACKS, armijo_step_size
from agents.projector import projection_direction

BETA, XI = 1e-3, 0.5  # thesis values


def _sqrt_abs_x(points):
    """f(x) = sqrt(|x_1|): concave away from 0, so the Polyak step f / f' = 2 x_1 overshoots."""
    return np.sqrt(np.abs(points[..., 0]))


def _linear_y(points):
    """f(x) = x_2 + 1: linear, the full step lands exactly on f = 0."""
    return points[..., 1] + 1.0


class _FunctionSet:
    """Functions f_i (callables on (..., dim) points) shared by every (trial, row) pair."""

    def __init__(self, *funcs):
        self.funcs = funcs

    def values(self, x):
        """(trials, rows, funcs) f_i(x) at one point per (trial, row)."""
        return np.stack([f(x) for f in self.funcs], axis=-1)

    def g_at(self, points, t, r):
        """Each function at its own point: points (pairs, funcs, dim) -> (pairs, funcs)."""
        return np.stack([f(points[:, i]) for i, f in enumerate(self.funcs)], axis=-1)


def _step(fs, x, grads, lam_prev, active=None, xi=XI):
    g = fs.values(x)
    active = np.ones(g.shape, bool) if active is None else active
    direction = projection_direction(g, grads, active & (g > 0))
    return armijo_step_size(fs.g_at, x, g, direction, active & (g > 0), np.asarray(lam_prev, float), beta=BETA, xi=xi)


X0 = np.array([[[1.0, 0.0]]])  # (trials=1, rows=1, dim=2)
GRAD_SQRT = np.array([[[[0.5, 0.0]]]])  # d sqrt(x_1) / dx at x_1 = 1
GRAD_LIN = np.array([[[[0.0, 1.0]]]])


def test_armijo_step_size_halves_once_when_the_full_step_overshoots():
    # f = sqrt|x_1| at x_1 = 1: the direction is f grad / ||grad||^2 = (2, 0). lambda = 1 gives
    # x_1 = -1, f = 1 > 1 - beta: fails. lambda = 1/2 gives x_1 = 0, f = 0: passes.
    fs = _FunctionSet(_sqrt_abs_x)
    lam, evals = _step(fs, X0, GRAD_SQRT, [[1.0]])
    assert lam[0, 0] == XI * 1.0
    assert evals[0, 0] == 2  # one function, tried at lambda and at xi lambda


def test_armijo_step_size_backtracks_by_xi():
    # xi = 0.3: lambda = 0.3 gives x_1 = 0.4, f = 0.632 <= 0.9997: one backtrack, lambda = xi.
    fs = _FunctionSet(_sqrt_abs_x)
    lam, _ = _step(fs, X0, GRAD_SQRT, [[1.0]], xi=0.3)
    assert lam[0, 0] == pytest.approx(0.3, rel=1e-15)


@pytest.mark.parametrize("lam_prev", [0.5, 0.25, 0.01])
def test_armijo_step_size_starts_from_previous_step_and_never_increases(lam_prev):
    # Steps 0.5, 0.25, 0.01 all pass on the first try, and the result is the previous step, not
    # lambda0 = 1 (which would fail here anyway).
    fs = _FunctionSet(_sqrt_abs_x)
    lam, evals = _step(fs, X0, GRAD_SQRT, [[lam_prev]])
    assert lam[0, 0] == lam_prev
    assert evals[0, 0] == 1


def test_armijo_step_size_sufficient_decrease_scales_with_the_trial_step():
    # The test is f(G) <= f(x) (1 - beta * step) with the *trial* step, not (1 - beta). Along the
    # supplied direction (1, 0) the function drops by phi(step) = 0.9 beta step^0.4: at step 1 the
    # drop 0.9 beta < beta fails, at step 1/2 the drop 0.68 beta >= 0.5 beta passes (but would
    # fail a (1 - beta) test, which no step here can pass).
    def f(p):
        s = np.clip(1.0 - p[..., 0], 0.0, None)
        return 1.0 - 0.9 * BETA * s**0.4

    fs = _FunctionSet(f)
    direction = np.array([[[[1.0, 0.0]]]])
    lam, evals = armijo_step_size(fs.g_at, X0, fs.values(X0), direction, np.ones((1, 1, 1), bool),
                                  np.ones((1, 1)), beta=BETA, xi=XI)
    assert lam[0, 0] == 0.5
    assert evals[0, 0] == 2


def test_armijo_step_size_tests_each_function_with_its_own_step():
    # f1 = sqrt|x_1| and f2 = x_2 + 1 at x = (1, 0). Own steps at lambda = 1: f1 -> (-1, 0), f1 = 1,
    # fails; f2 -> (1, -1), f2 = 0, passes. The CSGP combined step x - (d1 + d2) / 2 = (0, -0.5)
    # would pass for both (f1 = 0, f2 = 0.5), so a combined-step test would return 1. Alg. 3
    # returns 1/2.
    fs = _FunctionSet(_sqrt_abs_x, _linear_y)
    grads = np.concatenate([GRAD_SQRT, GRAD_LIN], axis=2)
    g = fs.values(X0)
    d = projection_direction(g, grads, np.ones(g.shape, bool))
    combined = X0 - 1.0 * d.sum(axis=2) / 2
    assert np.all(fs.values(combined) <= g * (1 - BETA))  # the construction discriminates
    lam, evals = _step(fs, X0, grads, [[1.0]])
    assert lam[0, 0] == 0.5
    assert evals[0, 0] == 4  # two functions, two trial steps


def test_armijo_step_size_ignores_inactive_functions():
    # f1 would force a backtrack, but it is not active (x outside Omega_f1, say): lambda stays 1.
    fs = _FunctionSet(_sqrt_abs_x, _linear_y)
    grads = np.concatenate([GRAD_SQRT, GRAD_LIN], axis=2)
    lam, evals = _step(fs, X0, grads, [[1.0]], active=np.array([[[False, True]]]))
    assert lam[0, 0] == 1.0
    assert evals[0, 0] == 1


def test_armijo_step_size_without_active_functions_keeps_lambda():
    fs = _FunctionSet(lambda p: -1.0 - p[..., 0] ** 2)  # f <= 0: already in the set
    lam, evals = _step(fs, X0, GRAD_SQRT, [[0.125]])
    assert lam[0, 0] == 0.125
    assert evals[0, 0] == 0


def test_armijo_step_size_caps_backtracks_at_max():
    # A function that never decreases: every trial step lambda xi^m, m = 0..40, fails. The rule is
    # capped at m = 40 [vlpnet's choice] and returns the last step it tried, lambda xi^40.
    fs = _FunctionSet(lambda p: np.ones(p.shape[:-1]))
    lam, evals = _step(fs, X0, GRAD_LIN, [[1.0]])
    assert evals[0, 0] == MAX_BACKTRACKS + 1
    assert lam[0, 0] == XI**MAX_BACKTRACKS


def test_armijo_step_size_nonincreasing_and_minimal_over_a_run(rng):
    # A whole run on 20 trials x 3 rows of two functions f_i(x) = ||x - c_i||^q_i - s_i
    # (q in [0.3, 1]: concave in r, so full steps often overshoot), x updated as in CSGP. The
    # step sizes never increase; each is the previous one times xi^m; it satisfies the test for
    # every active function; and when it was reduced, one step longer would have failed.
    trials, rows, n_f = 20, 3, 2
    c = rng.uniform(-3, 3, (trials, rows, n_f, 2))
    q = rng.uniform(0.3, 1.0, (trials, rows, n_f))
    s = rng.uniform(0.0, 0.5, (trials, rows, n_f))

    def values(points, t=slice(None), r=slice(None)):
        return np.linalg.norm(points - c[t, r], axis=-1) ** q[t, r] - s[t, r]

    def gradient(x):
        diff = x[:, :, None, :] - c
        dist = np.linalg.norm(diff, axis=-1)
        return (q * dist ** (q - 2.0))[..., None] * diff

    x = rng.uniform(-10, 10, (trials, rows, 2))
    lam = np.ones((trials, rows))
    reduced = 0
    for _ in range(30):
        g = values(x[:, :, None, :])
        active = g > 0
        d = projection_direction(g, gradient(x), active)
        lam_new, _ = armijo_step_size(lambda p, t, r: values(p, t, r), x, g, d, active, lam, beta=BETA, xi=XI)
        assert np.all(lam_new <= lam)
        m = np.log(lam_new / lam) / np.log(XI)
        assert_allclose(m, np.round(m), rtol=0, atol=1e-9)
        # postcondition: the returned step passes for every active function
        step = lam_new[..., None, None]
        g_new = values(x[:, :, None, :] - step * d)
        assert np.all(~active | (g_new <= g * (1 - BETA * lam_new[..., None])))
        # minimality: where lambda shrank, lambda / xi failed for some active function
        shrunk = lam_new < lam
        longer = (lam_new / XI)[..., None, None]
        g_longer = values(x[:, :, None, :] - longer * d)
        fails = np.any(active & (g_longer > g * (1 - BETA * (lam_new / XI)[..., None])), axis=-1)
        assert np.all(fails[shrunk])
        reduced += np.count_nonzero(shrunk)
        x = x - (lam_new / n_f)[..., None] * d.sum(axis=-2)
        lam = lam_new
    assert reduced > 10  # the run did exercise backtracking


def test_armijo_step_size_is_independent_per_trial_and_row():
    # Batched rows with different outcomes do not influence each other.
    fs = _FunctionSet(_sqrt_abs_x)
    x = np.array([[[1.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, 0.0]]])
    grads = np.broadcast_to(GRAD_SQRT, (2, 2, 1, 2))
    lam_prev = np.array([[1.0, 0.5], [0.25, 1.0]])
    lam, evals = _step(fs, x, grads, lam_prev)
    assert_array_equal(lam, [[0.5, 0.5], [0.25, 0.5]])
    assert_array_equal(evals, [[2, 1], [1, 2]])
