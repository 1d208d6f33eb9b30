"""Convergence classification of iterative runs: converged, limit cycle, stalled or diverged.

Pure numpy, no I/O: the in-process engine's results, the distributed runtime's traces and the CLI
all classify with ``classify_runs``. Keskin 2018 proves convergence only in the consistent case
(Props. 1-4); with Gaussian noise CCGP can limit-cycle (footnote 8), so a fixed
iteration budget needs telling "still converging" apart from "circling for ever".

Per trial the detector looks at the step norms s_n = ||x^(n) - x^(n-1)|| (the stacked vector of
all units, the per-trial term of eq. 5.103) and the trajectory. It cuts the run into windows of
W = max(``min_window``, n // 4) steps ending at the last one and takes each window's *level*, the
10%-trimmed mean step (robust to a rare spike, and steady for a periodic sequence, where a median
would flip between the values of the period). The *trend* r is the tail's level over the level
of the window before it; the *confinement* c is the diameter of the tail's iterates over their
path length: small when the iterate keeps revisiting one neighbourhood (a cycle of period p
travels W/p times round it, so c <= p/W), near 1 when it moves steadily one way.

1. **diverged**: a step or an iterate is not finite (or the caller flags the trial), or the
   steps grow: r > ``growth``, or three rising windows with the last > ``growth_run`` x the first,
   and still rising within the tail (its second half above its first: a burst that is dying
   down, as CCGP shows after a set switches, is not growth).
2. **converged**: the last ``min_window`` steps are all below ``tol`` (it fell below tol and
   stayed); ``iterations_to_tol`` is the first iteration after which every step is below tol.
3. **stalled** at the cap: still moving when the budget ran out, either still shrinking
   (r < ``shrink``: a slow approach or a damped oscillation) or moving steadily one way
   (c > ``steady``: a slow drift along a set boundary) without growing.
4. **limit cycle**: everything else, i.e. confined and not shrinking: the step norm stays
   bounded away from zero while the iterate revisits the same region, periodic or not.

For an exactly periodic tail the smallest period p (||x^(n) - x^(n-p)|| <= ``period_rtol`` x the
tail diameter over the whole tail, p <= W/2) is reported, 0 otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

__all__ = ["Convergence", "ConvergenceReport", "classify_runs"]


class Convergence(IntEnum):
    """How one run ended, judged from its trajectory.

    The one place that says "limit cycle": ``anchors.estimators.base.Status`` records only why an
    estimator stopped (delta rule, cap, non-finite iterate), and a limit cycle is not a stopping
    reason but a reading of the iterates after a run hit its cap.
    """

    CONVERGED = 0
    LIMIT_CYCLE = 1
    STALLED = 2
    DIVERGED = 3


@dataclass(frozen=True, eq=False)
class ConvergenceReport:
    """Per-trial classification.

    labels : (trials,) int ``Convergence`` codes.
    iterations_to_tol : (trials,) int, converged trials: the (1-based) iteration from which on every
        step is < tol, where the stopping rule with delta = tol^2 would stop; -1 for the others.
    period : (trials,) int, exact period of the tail (limit cycles), 0 if not periodic.
    confinement : (trials,) tail diameter / tail path length (nan for a tail that does not move).
    trend : (trials,) level of the tail / level of the window before it (1 for a single window).
    """

    labels: np.ndarray
    iterations_to_tol: np.ndarray
    period: np.ndarray
    confinement: np.ndarray
    trend: np.ndarray

    def counts(self) -> dict[str, int]:
        """Trials per class, every class listed ("converged", "limit_cycle", ...)."""
        return {c.name.lower(): int(np.count_nonzero(self.labels == c)) for c in Convergence}


def classify_runs(
    step_norms: np.ndarray,
    trajectory: np.ndarray,
    *,
    tol: float,
    non_finite: np.ndarray | None = None,
    min_window: int = 10,
    growth: float = 2.0,
    growth_run: float = 1.5,
    shrink: float = 0.8,
    steady: float = 0.5,
    period_rtol: float = 1e-6,
) -> ConvergenceReport:
    """Classify every trial of a run.

    step_norms : (trials, n) m, ||x^(n) - x^(n-1)|| per trial (engine extras["step_norms"]).
    trajectory : (n + 1, trials, ...) m, the iterates x^(0..n) (engine ``history``).
    tol : m, a step below it counts as no motion (e.g. sqrt(delta) of the stopping rule).
    non_finite : (trials,) bool, trials the caller already knows went non-finite.
    growth : a tail level above growth x the window before is growth.
    growth_run : three rising windows whose last is growth_run x the first are growth.
    shrink : a tail level below shrink x the window before is still shrinking.
    steady : confinement above which the tail counts as moving steadily in one direction.
    """
    s = np.asarray(step_norms, dtype=float)
    if s.ndim != 2:
        raise ValueError(f"step_norms must be (trials, n), got shape {s.shape}")
    trials, n = s.shape
    if np.shape(trajectory)[:2] != (n + 1, trials):
        raise ValueError(f"trajectory has shape {np.shape(trajectory)}, expected ({n + 1}, {trials}, ...)")
    x = np.asarray(trajectory, dtype=float).reshape(n + 1, trials, -1)
    if tol <= 0 or not np.isfinite(tol):
        raise ValueError(f"tol must be a positive number, got {tol}")
    if n == 0:
        empty = np.zeros(trials, np.int64)
        return ConvergenceReport(np.full(trials, Convergence.STALLED), empty - 1, empty,
                                 np.full(trials, np.nan), np.full(trials, np.nan))
    bad = ~np.all(np.isfinite(s), axis=1) | ~np.all(np.isfinite(x), axis=(0, 2))
    if non_finite is not None:
        bad |= np.asarray(non_finite, bool)
    s = np.where(np.isfinite(s), s, np.inf)
    w = min(max(min_window, n // 4), n)

    below = s < tol
    # 0-based index of the last step >= tol; the 1-based iteration after it is the first of the
    # small steps that never end, where the delta rule (delta = tol^2) stops an engine run
    last_above = np.where(below.all(axis=1), -1, n - 1 - np.argmax(~below[:, ::-1], axis=1))
    iterations_to_tol = last_above + 2
    converged = below[:, -min(min_window, n):].all(axis=1)

    tail = s[:, -w:]
    level = _window_levels(s, w)  # (trials, windows), oldest first, the last one is the tail
    tiny = np.finfo(float).tiny
    trend = (level[:, -1] + tiny) / (level[:, -2] + tiny) if level.shape[1] > 1 else np.ones(trials)
    growing = trend > growth
    if level.shape[1] > 2:  # three windows in a row, each above the one before (e.g. linear growth)
        rising = np.all(np.diff(level[:, -3:], axis=1) > 0, axis=1)
        growing |= rising & (level[:, -1] > growth_run * level[:, -3] + tiny)
    halves = _window_levels(s[:, -w:], max(w // 2, 1))  # a burst that is dying down is not growth
    growing &= halves[:, -1] > halves[:, 0]

    pts = np.nan_to_num(x[-(w + 1):], nan=0.0, posinf=0.0, neginf=0.0)  # (w+1, trials, k)
    centre = pts.mean(axis=0)
    diameter = 2.0 * np.max(np.linalg.norm(pts - centre, axis=-1), axis=0)
    path = np.sum(np.where(np.isfinite(tail), tail, 0.0), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        confinement = np.where(path > 0, np.minimum(diameter / path, 1.0), np.nan)
    moving_steadily = confinement > steady

    labels = np.full(trials, Convergence.LIMIT_CYCLE, np.int64)
    labels[trend < shrink] = Convergence.STALLED
    labels[moving_steadily] = Convergence.STALLED
    labels[growing] = Convergence.DIVERGED
    labels[converged] = Convergence.CONVERGED
    labels[bad] = Convergence.DIVERGED
    iterations_to_tol = np.where(labels == Convergence.CONVERGED, iterations_to_tol, -1)
    return ConvergenceReport(
        labels=labels, iterations_to_tol=iterations_to_tol,
        period=_periods(pts, diameter, period_rtol) * (labels == Convergence.LIMIT_CYCLE),
        confinement=confinement, trend=trend,
    )


def _periods(pts: np.ndarray, diameter: np.ndarray, rtol: float) -> np.ndarray:
    """(trials,) smallest p <= w/2 with x^(n) == x^(n-p) (to rtol x diameter) over the tail, else 0."""
    w = pts.shape[0] - 1
    period = np.zeros(pts.shape[1], np.int64)
    for p in range(w // 2, 0, -1):  # descending, so the smallest matching p is written last
        gap = np.max(np.linalg.norm(pts[p:] - pts[:-p], axis=-1), axis=0)
        period = np.where((gap <= rtol * diameter) & (diameter > 0), p, period)
    return period


def _window_levels(s: np.ndarray, w: int) -> np.ndarray:
    """(trials, windows) 10%-trimmed mean step of consecutive w-step windows ending at the last
    step, oldest first: robust to a rare spike, and steady for a periodic sequence."""
    k = s.shape[1] // w
    windows = np.sort(s[:, s.shape[1] - k * w:].reshape(s.shape[0], k, w), axis=-1)
    cut = w // 10
    return windows[..., cut: w - cut].mean(axis=-1)
