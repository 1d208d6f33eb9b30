"""One result record for every estimator: the cooperative algorithms, the MLE and the
single-receiver estimators (after scipy's OptimizeResult and pymanopt's result dataclass).

Results are batched: a single trial is ``trials = 1``; there is no second code path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["Status", "STATUS_MESSAGES", "EstimateResult"]


class Status(IntEnum):
    """Why an iterative estimator stopped (one code per trial)."""

    DELTA_REACHED = 0
    MAX_ITERATIONS = 1
    LIMIT_CYCLE = 2
    NON_FINITE = 3
    SOLVED = 4  # a non-iterative or externally solved estimate (e.g. the multistart MLE)


STATUS_MESSAGES = {
    Status.DELTA_REACHED: "the squared step fell below delta",
    Status.MAX_ITERATIONS: "the iteration cap was reached",
    Status.LIMIT_CYCLE: "the iterates settled into a limit cycle",
    Status.NON_FINITE: "a non-finite iterate appeared; the last finite one is returned",
    Status.SOLVED: "the solver returned its best estimate",
}


@dataclass(frozen=True, eq=False)
class EstimateResult:
    """Estimates of every unit over a batch of Monte Carlo trials.

    Attributes
    ----------
    x : (trials, units, dim) m, the estimates.
    iterations : (trials,) int, iterations run.
    status : (trials,) int, ``Status`` codes.
    projections : (trials,) int, gradient-projector evaluations (Armijo trials included).
    residuals : (iterations_max,) or None, the average residual of eq. 5.103 per iteration.
    history : (iterations_max + 1, trials, units, dim) or None, kept if ``record_history``.
    cost : (trials,) or None, the final objective where the estimator has one.
    extras : estimator-specific arrays (e.g. rotations of a pose estimator).
    """

    x: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    projections: np.ndarray | None = None
    residuals: np.ndarray | None = None
    history: np.ndarray | None = None
    cost: np.ndarray | None = None
    extras: dict = field(default_factory=dict)

    @property
    def converged(self) -> np.ndarray:
        """(trials,) bool: stopped by the delta rule (or solved)."""
        return np.isin(self.status, (Status.DELTA_REACHED, Status.SOLVED))

    @property
    def message(self) -> str:
        """One line counting the trials by stopping reason."""
        codes, counts = np.unique(self.status, return_counts=True)
        return "; ".join(f"{n} x {STATUS_MESSAGES[Status(c)]}" for c, n in zip(codes, counts))
