"""Shared pieces of the searches of Zhou et al. 2018 (PASS, PSO, SA, grid) over alpha = [x; u].

The objective is the log-likelihood of eqs. 7-8 over the lit set Omega_R (the observed links),
log p(z | alpha) = -1/2 sum ((z - h(alpha)) / sigma)^2, evaluated for whole batches of candidates
(trials, candidates, 3). Feasibility [default]: x is clipped into the room and u renormalised
after every move; initial states are uniform in the room and on the upper hemisphere [default].
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from anchors.estimators.base import EstimateResult, PoseProblem, Status
from anchors.estimators.pose_result import UP, flag_degenerate, pose_result
from channel.pose.pointing import check_pointing_model, pointing_gains

__all__ = ["log_likelihood", "project", "random_states", "rotation_to", "pointing_estimate", "check_problem"]


def check_problem(problem: PoseProblem) -> None:
    """ValueError unless the problem is the one-PD model of Zhou et al. 2018."""
    check_pointing_model(problem.model)


def log_likelihood(problem: PoseProblem, y: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(trials, n) log p(z | x, u) up to a constant (eqs. 7-8); y (trials, 1, leds), x, u (trials, n, 3)."""
    h = pointing_gains(problem.model, x, u)  # (trials, n, leds)
    res = np.where(problem.observed[0], y[:, None, 0, :] - h, 0.0)
    return -0.5 * np.sum(res**2, axis=-1) / problem.sigma_w**2


def project(x: np.ndarray, u: np.ndarray, room: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip x into [0, room] and renormalise u (a zero u becomes n0) [default]."""
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    u = np.where(norm > 1e-12, u / np.where(norm > 1e-12, norm, 1.0), UP)
    return np.clip(x, 0.0, room), u


def random_states(rng: np.random.Generator, shape: tuple[int, ...], room: np.ndarray):
    """x uniform in the room, u uniform on the upper unit hemisphere, each (*shape, 3)."""
    x = rng.uniform(0.0, 1.0, (*shape, 3)) * room
    g = rng.standard_normal((*shape, 3))
    g[..., 2] = np.abs(g[..., 2])
    return x, g / np.linalg.norm(g, axis=-1, keepdims=True)


def rotation_to(u: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotation taking n0 = e_z to the unit vectors u (..., 3)."""
    u = np.asarray(u, float)
    axis = np.cross(UP, u)
    sin, cos = np.linalg.norm(axis, axis=-1), u[..., 2]
    angle = np.arctan2(sin, cos)
    unit_axis = np.where((sin > 1e-12)[..., None], axis / np.where(sin > 1e-12, sin, 1.0)[..., None],
                         np.array([1.0, 0.0, 0.0]))
    shape = u.shape[:-1]
    return Rotation.from_rotvec((unit_axis * angle[..., None]).reshape(-1, 3)).as_matrix().reshape(*shape, 3, 3)


def pointing_estimate(
    problem: PoseProblem,
    y: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    *,
    iterations: int,
    evaluations: int,
    x_history: np.ndarray | None = None,
    u_history: np.ndarray | None = None,
    **extras: np.ndarray,
) -> EstimateResult:
    """The EstimateResult of a search ending at x, u (trials, 3); histories (iterations+1, trials, 3)."""
    x, u = project(x, u, problem.room)
    cost = -log_likelihood(problem, y, x[:, None], u[:, None])[:, 0]
    status = flag_degenerate(np.full(len(x), int(Status.MAX_ITERATIONS)), problem, y, 5)
    return pose_result(x, rotation_to(u), cost=cost, iterations=np.full(len(x), iterations), status=status,
                       r_history=x_history, R_history=None if u_history is None else rotation_to(u_history),
                       evaluations=evaluations, **extras)
