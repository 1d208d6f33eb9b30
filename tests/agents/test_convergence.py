"""The convergence classifier on constructed trajectories whose fate is known by construction."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from agents.convergence import Convergence, classify_runs

N = 300  # the thesis' residual-curve budget
TOL = 1e-5
V = np.array([0.6, -0.8, 0.0, 0.0])  # a unit direction in the stacked (units * dim) space
X_STAR = np.array([2.0, 5.0, 6.0, 6.0])


def _steps(traj: np.ndarray) -> np.ndarray:
    """(trials, n) step norms of a (n + 1, trials, k) trajectory, as the engine records them."""
    return np.linalg.norm(np.diff(traj, axis=0), axis=-1).T


def _one(points: np.ndarray) -> np.ndarray:
    """(n + 1, 1, k) trajectory of a single trial from (n + 1, k) points."""
    return points[:, None, :]


def _classify(traj: np.ndarray, **kw):
    return classify_runs(_steps(traj), traj, tol=TOL, **kw)


def _two_point_cycle() -> np.ndarray:
    n = np.arange(N + 1)[:, None]
    transient = X_STAR + 3.0 * 0.5**n * V  # settles, then alternates between two points
    cycle = X_STAR + np.where(n % 2 == 0, 0.05, -0.05) * np.array([0.0, 0.0, 1.0, 0.0])
    return _one(np.where(n < 20, transient, cycle))


def _geometric(q: float = 0.8) -> np.ndarray:
    n = np.arange(N + 1)[:, None]
    return _one(X_STAR + q**n * V)


def _slow_approach() -> np.ndarray:
    """Steps 1/(n+1)^1.5 along a line: still clearly decreasing at the cap, far above tol."""
    n = np.arange(N + 1)
    return _one(X_STAR + np.cumsum(1.0 / (n + 1.0) ** 1.5)[:, None] * V)


def _damped_oscillation() -> np.ndarray:
    n = np.arange(N + 1)[:, None]
    return _one(X_STAR + 0.995**n * np.where(n % 2 == 0, 1.0, -1.0) * V)


def _geometric_growth() -> np.ndarray:
    n = np.arange(N + 1)[:, None]
    return _one(X_STAR + 1e-3 * 1.03**n * V)


def _linear_growth_oscillation() -> np.ndarray:
    n = np.arange(N + 1)[:, None]
    return _one(X_STAR + 1e-2 * n * np.where(n % 2 == 0, 1.0, -1.0) * V)


def _chaotic_bounded(rng: np.random.Generator) -> np.ndarray:
    """A logistic-map orbit in a box: bounded, never periodic, steps bounded away from zero."""
    u = np.empty((N + 1, 4))
    u[0] = rng.uniform(0.2, 0.8, 4)
    for k in range(N):
        u[k + 1] = 3.99 * u[k] * (1.0 - u[k])
    return _one(X_STAR + 0.1 * u)


def test_classify_two_point_cycle_is_limit_cycle_of_period_2():
    r = _classify(_two_point_cycle())
    assert r.labels[0] == Convergence.LIMIT_CYCLE
    assert r.period[0] == 2
    assert r.iterations_to_tol[0] == -1
    assert r.confinement[0] < 0.05


def test_classify_chaotic_bounded_orbit_is_limit_cycle_without_period(rng):
    r = _classify(_chaotic_bounded(rng))
    assert r.labels[0] == Convergence.LIMIT_CYCLE
    assert r.period[0] == 0


def test_classify_geometric_sequence_converges_at_closed_form_iteration():
    q = 0.8
    r = _classify(_geometric(q))
    assert r.labels[0] == Convergence.CONVERGED
    # step n (1-based) is q^(n-1) (1 - q): the first below TOL is the iteration where it stops
    expected = int(np.floor(np.log(TOL / (1 - q)) / np.log(q))) + 2
    assert (1 - q) * q ** (expected - 1) < TOL <= (1 - q) * q ** (expected - 2)
    assert r.iterations_to_tol[0] == expected


def test_classify_slow_approach_cut_at_cap_is_stalled():
    r = _classify(_slow_approach())
    assert r.labels[0] == Convergence.STALLED
    assert r.confinement[0] > 0.9  # moving steadily one way


def test_classify_damped_oscillation_is_stalled_not_limit_cycle():
    r = _classify(_damped_oscillation())
    assert r.labels[0] == Convergence.STALLED
    assert r.confinement[0] < 0.1 and r.trend[0] < 0.8


@pytest.mark.parametrize("make", [_geometric_growth, _linear_growth_oscillation])
def test_classify_growing_steps_is_diverged(make):
    assert _classify(make()).labels[0] == Convergence.DIVERGED


def test_classify_nan_is_diverged():
    traj = _geometric()
    traj[150, 0, 1] = np.nan
    assert _classify(traj).labels[0] == Convergence.DIVERGED


def test_classify_flagged_non_finite_is_diverged():
    """The engine keeps the last finite iterate and stops the trial: steps are 0 afterwards."""
    traj = _geometric()
    traj[100:] = traj[99]
    r = _classify(traj, non_finite=np.array([True]))
    assert r.labels[0] == Convergence.DIVERGED
    assert _classify(traj).labels[0] == Convergence.CONVERGED


def test_classify_engine_stop_is_converged():
    """A trial the delta rule stopped early has zero steps afterwards and converged."""
    traj = _geometric(0.5)
    traj[40:] = traj[39]
    r = _classify(traj)
    assert r.labels[0] == Convergence.CONVERGED
    assert 1 <= r.iterations_to_tol[0] <= 40


def test_classify_batch_equals_single_trials(rng):
    makers = [_two_point_cycle(), _geometric(), _slow_approach(), _damped_oscillation(), _geometric_growth(),
              _chaotic_bounded(rng)]
    batch = np.concatenate(makers, axis=1)
    together = _classify(batch)
    alone = [_classify(t) for t in makers]
    assert_array_equal(together.labels, [a.labels[0] for a in alone])
    assert_array_equal(together.iterations_to_tol, [a.iterations_to_tol[0] for a in alone])
    assert together.counts() == {"converged": 1, "limit_cycle": 2, "stalled": 2, "diverged": 1}


def test_classify_rejects_mismatched_shapes():
    traj = _geometric()
    with pytest.raises(ValueError, match="trajectory has shape"):
        classify_runs(_steps(traj), traj[1:], tol=TOL)
    with pytest.raises(ValueError, match="tol must be"):
        classify_runs(_steps(traj), traj, tol=0.0)


def test_classify_dying_burst_is_not_diverged():
    """A late jump that then decays (CCGP after an active set switches) is still settling."""
    n = np.arange(N + 1)[:, None]
    settle = X_STAR + 0.9**n * V
    kicked = X_STAR + 0.5 * V + 0.3 * 0.97 ** (n - 240) * V
    r = _classify(_one(np.where(n < 240, settle, kicked)))
    assert r.trend[0] > 2.0  # the tail is far above the window before it ...
    assert r.labels[0] == Convergence.STALLED  # ... but shrinking within it
