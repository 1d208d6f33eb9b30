"""What every pose estimator returns, and the test of a degenerate geometry.

A pose estimate is an ``EstimateResult`` with x (trials, 1, 3) m and the rotation, the pointing
axis R n0 and the cost in ``extras`` (see ``PoseEstimator``). A trial whose measurements light
fewer links than there are unknowns cannot determine them: it is flagged ``Status.DEGENERATE``
and keeps its (finite) fallback estimate, never NaN.
"""

from __future__ import annotations

import numpy as np

from anchors.estimators.base import EstimateResult, PoseProblem, Status

__all__ = ["pose_result", "lit_link_count", "flag_degenerate", "UP"]

UP = np.array([0.0, 0.0, 1.0])  # n0, the receiver's reference normal (Shen, Li, Steendam 2020, Sec. II)
_LIT_SIGMAS = 3.0  # a link counts as lit above 3 sigma_w (the gate of the DLT of Shen et al. 2020, Sec. IV)


def lit_link_count(problem: PoseProblem, y: np.ndarray) -> np.ndarray:
    """(trials,) number of observed links whose measurement exceeds 3 sigma_w."""
    return np.sum(problem.observed & (y > _LIT_SIGMAS * problem.sigma_w), axis=(-2, -1))


def flag_degenerate(status: np.ndarray, problem: PoseProblem, y: np.ndarray, unknowns: int) -> np.ndarray:
    """``status`` with DEGENERATE where fewer links are lit than there are unknowns."""
    return np.where(lit_link_count(problem, y) < unknowns, int(Status.DEGENERATE), status)


def pose_result(
    r: np.ndarray,
    R: np.ndarray,
    *,
    cost: np.ndarray,
    iterations: np.ndarray,
    status: np.ndarray,
    r_history: np.ndarray | None = None,
    R_history: np.ndarray | None = None,
    evaluations: int | None = None,
    **extras: np.ndarray,
) -> EstimateResult:
    """The EstimateResult of r (trials, 3), R (trials, 3, 3); histories (iterations+1, trials, ...)."""
    trials = r.shape[0]
    more = dict(extras, rotation=R, pointing=R @ UP)
    if R_history is not None:
        more["rotation_history"] = R_history
    if evaluations is not None:
        more["evaluations"] = np.full(trials, evaluations)
    return EstimateResult(
        x=np.asarray(r, float)[:, None, :],
        iterations=np.broadcast_to(np.asarray(iterations, int), (trials,)).copy(),
        status=np.broadcast_to(np.asarray(status, int), (trials,)).copy(),
        history=None if r_history is None else np.asarray(r_history)[:, :, None, :],
        cost=np.asarray(cost, float),
        extras=more,
    )
