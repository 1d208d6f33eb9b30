"""Least squares on SO(3) x R^3 for the pose model of Shen, Li, Steendam 2020: cost, Gauss-Newton, line search.

f(r, R) = 1/2 ||y - h(r, R)||^2 / sigma_w^2 over the observed links (the negative log-likelihood of
eqs. 8-10 up to a constant). The Gauss-Newton step of eqs. 11 and 15 is
Delta = -(grad h)^+ (h - y), applied as r + alpha Delta_r, exp((alpha Delta_R)^) R. [default]
alpha = 1 halved until f decreases (at most 20 halvings), ||alpha Delta_R|| capped at pi,
stop at ||Delta|| < 1e-10 or after the iteration cap. All trials move together; a finished trial
is frozen. ``columns = 3`` fixes R (the position-only baseline BAS of the same paper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import PoseProblem, Status
from channel.pose.receiver import pose_gains, pose_jacobian, retract

__all__ = ["cost", "stacked_jacobian", "line_search", "cap_rotation", "gauss_newton", "GaussNewtonPath"]


def cost(problem: PoseProblem, y: np.ndarray, r: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(...,) 1/2 sum over observed links of ((h - y) / sigma_w)^2; y broadcasts against h."""
    res = np.where(problem.observed, pose_gains(problem.model, r, R) - y, 0.0)
    return 0.5 * np.sum(res**2, axis=(-2, -1)) / problem.sigma_w**2


def stacked_jacobian(problem: PoseProblem, y: np.ndarray, r: np.ndarray, R: np.ndarray):
    """Residuals h - y (trials, links) and Jacobian (trials, links, 6) over the observed links."""
    h, jac = pose_jacobian(problem.model, r, R)
    obs = problem.observed
    return (h - y)[:, obs], jac[:, obs, :]


def cap_rotation(delta: np.ndarray, limit: float) -> np.ndarray:
    """Scale each (..., 6) step so that ||alpha Delta_R|| <= limit (eq. 19a: exp is 2 pi periodic)."""
    norm = np.linalg.norm(delta[..., 3:], axis=-1, keepdims=True)
    return delta * np.minimum(1.0, limit / np.where(norm > 0, norm, 1.0))


def line_search(merit, base: np.ndarray, alpha_max: np.ndarray, halvings: int, active: np.ndarray) -> np.ndarray:
    """(trials,) the largest alpha_max 2^-k, k = 0..halvings, with merit(alpha) < base, else 0.

    merit : (idx, alphas (n, K)) -> (n, K) merit values of the trials ``idx``. Only ``active``
    trials search (the others get 0): the full step first, then blocks of halvings for the trials
    still without a decrease.
    """
    chosen = np.zeros(len(base))
    todo = np.flatnonzero(active)
    k = 0
    for block in (1, 4, halvings):
        ks = np.arange(k, min(k + block, halvings + 1))
        if not ks.size or not todo.size:
            break
        alphas = alpha_max[todo, None] * 0.5**ks
        better = merit(todo, alphas) < base[todo, None]  # False for NaN
        hit = better.any(axis=1)
        chosen[todo[hit]] = alphas[hit, np.argmax(better[hit], axis=1)]
        todo = todo[~hit]
        k = ks[-1] + 1
    return chosen


@dataclass(frozen=True)
class GaussNewtonPath:
    r: np.ndarray  # (trials, 3)
    R: np.ndarray  # (trials, 3, 3)
    cost: np.ndarray  # (trials,)
    iterations: np.ndarray  # (trials,)
    status: np.ndarray  # (trials,)
    r_history: np.ndarray | None  # (iterations+1, trials, 3)
    R_history: np.ndarray | None


def gauss_newton(
    problem: PoseProblem,
    y: np.ndarray,
    r0: np.ndarray,
    R0: np.ndarray,
    *,
    columns: int = 6,
    max_iterations: int = 30,
    tol: float = 1e-10,
    halvings: int = 20,
    record_history: bool = False,
) -> GaussNewtonPath:
    """Gauss-Newton on SO(3) x R^3 (eqs. 11, 15) from (r0, R0), batched over trials.

    halvings = 0 is the paper's pure alpha = 1 step (accepted even if f grows).
    """
    r, R = np.array(r0, float), np.array(R0, float)
    trials = len(r)
    f = cost(problem, y, r, R)
    active = np.ones(trials, bool)
    iterations = np.zeros(trials, int)
    status = np.full(trials, int(Status.MAX_ITERATIONS))
    r_hist, R_hist = [r.copy()], [R.copy()]
    for _ in range(max_iterations):
        if not active.any():
            break
        res, jac = stacked_jacobian(problem, y, r, R)
        delta = np.zeros((trials, 6))
        delta[:, :columns] = -np.einsum("tkm,tm->tk", np.linalg.pinv(jac[..., :columns]), res)  # eq. 11
        delta = cap_rotation(delta, np.pi)
        small = np.linalg.norm(delta, axis=-1) < tol
        if halvings:
            def merit(idx, alphas):
                rc, Rc = retract(r[idx, None], R[idx, None], alphas[..., None] * delta[idx, None])
                return cost(problem, y[idx, None], rc, Rc)
            alpha = line_search(merit, f, np.ones(trials), halvings, active)
        else:
            alpha = np.ones(trials)
        move = active & ~small & (alpha > 0)
        r_new, R_new = retract(r, R, alpha[:, None] * delta)  # eq. 15
        f_new = cost(problem, y, r_new, R_new)
        finite = np.isfinite(f_new) & np.all(np.isfinite(r_new), axis=-1)
        status = np.where(active & move & ~finite, int(Status.NON_FINITE), status)
        move &= finite
        r, R, f = np.where(move[:, None], r_new, r), np.where(move[:, None, None], R_new, R), np.where(move, f_new, f)
        iterations += active
        done = active & (small | (alpha == 0))
        status = np.where(done, int(Status.DELTA_REACHED), status)
        active &= ~done & (status != Status.NON_FINITE)
        if record_history:
            r_hist.append(r.copy())
            R_hist.append(R.copy())
    return GaussNewtonPath(r, R, f, iterations, status, np.stack(r_hist) if record_history else None,
                           np.stack(R_hist) if record_history else None)
