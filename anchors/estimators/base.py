"""One result record for every estimator: the cooperative algorithms (the batched engine, the
csgp-ml refinement), the multistart MLE and the single-receiver pose estimators (after scipy's
OptimizeResult and pymanopt's result dataclass).

Results are batched: a single trial is ``trials = 1``; there is no second code path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar

import numpy as np

from anchors.estimators.constraints import Boolean, Constraint, Validated
from channel.pose.receiver import PoseModel

__all__ = ["Status", "STATUS_MESSAGES", "EstimateResult", "PoseProblem", "PoseEstimator"]


class Status(IntEnum):
    """Why an estimator stopped (one code per trial).

    These are stopping reasons, known when the run ends. Whether a run that hit the iteration cap
    was circling in a limit cycle, still converging or drifting is a judgement about its whole
    trajectory: ``agents.convergence.Convergence`` (from ``classify_runs``) is the one place that
    says "limit cycle". No estimator stops because of a cycle, so Status has no such code (the
    former value 2 stays unused, so stored codes keep their meaning).
    """

    DELTA_REACHED = 0
    MAX_ITERATIONS = 1
    NON_FINITE = 3
    SOLVED = 4  # a non-iterative or externally solved estimate (e.g. the multistart MLE)
    DEGENERATE = 5  # the geometry cannot determine the unknowns; the estimate is only a fallback


STATUS_MESSAGES = {
    Status.DELTA_REACHED: "the squared step fell below delta",
    Status.MAX_ITERATIONS: "the iteration cap was reached",
    Status.NON_FINITE: "a non-finite iterate appeared; the last finite one is returned",
    Status.SOLVED: "the solver returned its best estimate",
    Status.DEGENERATE: "too few usable links for the unknowns: the estimate is a fallback, not a fix",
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
    residuals : (iterations_max,) or None, the average residual per iteration (Keskin 2018,
        eq. 5.103).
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


@dataclass(frozen=True, eq=False)
class PoseProblem:
    """One receiver to localise from the anchors alone (Shen, Li, Steendam 2020; Zhou et al. 2018).

    Attributes
    ----------
    model : ``channel.pose.receiver.PoseModel``, the receiver (body frame) and the LEDs it may hear.
    observed : (pds, leds) bool, the links that are measured (all pairs in Shen et al. 2020, the
        lit set Omega_R in Zhou et al. 2018).
    sigma_w : W, the noise std of every measurement (known to the estimator).
    room : (3,) m, the room is the box [0, room].
    height_m : the receiver's height if known (the trilateration baseline needs it), else None.
    """

    model: PoseModel
    observed: np.ndarray
    sigma_w: float
    room: np.ndarray
    height_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "observed", np.asarray(self.observed, dtype=bool))
        object.__setattr__(self, "room", np.asarray(self.room, dtype=float))
        shape = (self.model.n_pds, self.model.n_leds)
        if self.observed.shape != shape:
            raise ValueError(f"observed must have shape {shape}, got {self.observed.shape}")
        if not (np.isfinite(self.sigma_w) and self.sigma_w > 0):
            raise ValueError(f"sigma_w must be a positive finite number, got {self.sigma_w}")
        if self.room.shape != (3,) or not np.all(self.room > 0):
            raise ValueError(f"room must be 3 positive sizes, got {self.room}")


@dataclass(frozen=True, kw_only=True)
class PoseEstimator(Validated):
    """Shared interface of the single-receiver pose estimators.

    Each estimator is a frozen keyword-only dataclass of its parameters, which declares a
    constraint for every one in ``PARAMETER_CONSTRAINTS`` (merged along the bases); a bad value
    raises ValueError naming it when the estimator is built. ``estimate`` checks its inputs and
    calls ``_estimate``, which subclasses implement and which does no checks. Results carry x
    (trials, 1, 3) m, ``extras["rotation"]`` (trials, 3, 3), ``extras["pointing"]`` (trials, 3)
    (the world axis of the receiver, R n0), the cost 1/2 ||y - h||^2 / sigma^2 and, with
    ``record_history``, per-iteration ``history`` (iterations+1, trials, 1, 3) and
    ``extras["rotation_history"]`` (iterations+1, trials, 3, 3).
    """

    record_history: bool = False

    PARAMETER_CONSTRAINTS: ClassVar[dict[str, Constraint]] = {"record_history": Boolean()}

    def estimate(self, measurements: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        """Estimate the pose from measurements (trials, pds, leds) W (unobserved entries ignored)."""
        if not isinstance(problem, PoseProblem):
            raise TypeError(f"problem must be a PoseProblem, got {type(problem).__name__}")
        y = np.asarray(measurements, dtype=float)
        shape = (problem.model.n_pds, problem.model.n_leds)
        if y.ndim != 3 or y.shape[1:] != shape:
            raise ValueError(f"measurements must have shape (trials, {shape[0]}, {shape[1]}), got {y.shape}")
        if y.shape[0] < 1:
            raise ValueError("measurements must hold at least one trial")
        if not np.all(np.isfinite(y[:, problem.observed])):
            raise ValueError("measurements must be finite on the observed links")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        return self._estimate(np.where(problem.observed, y, 0.0), problem, rng=rng)

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        raise NotImplementedError
