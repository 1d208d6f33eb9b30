"""Alg. 3: the Armijo-like step-size rule J({f_i}, lambda, beta, xi, x) (thesis eq. 5.53/5.58).

Returns lambda * xi^m with m the smallest integer >= 0 such that, for *every* function f_i in the
set, f_i(G_{f_i}^{lambda xi^m}(x)) <= f_i(x) (1 - beta lambda xi^m): each function is tested with
its own projector step, as Alg. 3 is written. Functions with f_i(x) <= 0 or x outside Omega_{f_i} are left
out (their G is the identity and the test holds trivially). lambda is the previous step size, so
every step-size sequence is nonincreasing. [choice] m is capped at 40 (never reached in the
thesis network).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["armijo_step_size", "MAX_BACKTRACKS"]

MAX_BACKTRACKS = 40


def armijo_step_size(
    g_at: Callable[[np.ndarray], np.ndarray],
    x: np.ndarray,
    g: np.ndarray,
    direction: np.ndarray,
    active: np.ndarray,
    lam_prev: np.ndarray,
    *,
    beta: float,
    xi: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Step sizes (trials, rows) and projector evaluations spent (trials, rows).

    g_at : maps trial points (trials, rows, funcs, dim) to each function's value at its own point.
    x : (trials, rows, dim) the point; g : (trials, rows, funcs) f_i(x).
    direction : (trials, rows, funcs, dim) f+ grad f / ||grad f||^2 (eq. 5.40).
    active : (trials, rows, funcs) the functions that take part in the test.
    """
    lam = np.array(lam_prev, dtype=float, copy=True)
    evals = np.zeros(lam.shape, dtype=np.int64)
    pending = np.any(active, axis=-1)
    trial = lam.copy()
    for _ in range(MAX_BACKTRACKS + 1):
        if not pending.any():
            break
        t, r = np.nonzero(pending)
        step = trial[t, r][:, None]
        points = x[t, r][:, None, :] - step[..., None] * direction[t, r]
        values = g_at(points, t, r)
        ok_f = ~active[t, r] | (values <= g[t, r] * (1.0 - beta * step))
        ok = np.all(ok_f, axis=-1)
        evals[t, r] += np.count_nonzero(active[t, r], axis=-1)
        lam[t[ok], r[ok]] = trial[t[ok], r[ok]]
        pending[t[ok], r[ok]] = False
        trial[pending] *= xi
    lam[pending] = trial[pending] / xi  # cap reached: the last step tried, lambda xi^MAX_BACKTRACKS
    return lam, evals
