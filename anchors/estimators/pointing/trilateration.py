"""Geometric trilateration with perfect alignment and a known height (baseline [14] of Zhou et al. 2018).

The receiver is assumed to point straight up and every LED straight down, so cos phi = cos theta
= dz / rho and h = K dz^(g+1) / rho^(g+3) with K = (g+1) P_t A / (2 pi) (eq. 3); inverting the RSS
gives rho, and the horizontal ranges d^2 = rho^2 - dz^2. Subtracting the mean range equation from
each (x - x_i)^2 + (y - y_i)^2 = d_i^2 leaves a linear least-squares problem in (x, y) [default].
Uses the lit links only; fewer than 3 lit LEDs, or collinear ones, is DEGENERATE. Position only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem, Status
from anchors.estimators.spo.manifold_ls import cost
from anchors.estimators.pose_result import pose_result

__all__ = ["Trilateration"]


@dataclass(frozen=True, kw_only=True)
class Trilateration(PoseEstimator):
    """Range-based position with the orientation assumed aligned (R = I), height known.

    Parameters
    ----------
    record_history : keep the one-point history (the only parameter).
    """

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        if problem.height_m is None:
            raise ValueError("trilateration needs the receiver height (PoseProblem.height_m)")
        m = problem.model
        trials, z = len(y), problem.height_m
        power = np.where(problem.observed, y, 0.0).max(axis=1)  # (trials, leds): the best PD of each LED
        lit = (power > 3.0 * problem.sigma_w) & problem.observed.any(axis=0)
        dz = m.led_position[:, 2] - z
        order = m.led_order
        K = (order + 1.0) * m.led_power_w * m.pd_area_m2.max() / (2.0 * np.pi)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (K * np.abs(dz) ** (order + 1.0) / np.where(lit, power, 1.0)) ** (1.0 / (order + 3.0))
        d2 = np.clip(rho**2 - dz**2, 0.0, None)
        w = lit.astype(float)
        n = w.sum(axis=1, keepdims=True)
        xy = m.led_position[:, :2]
        # mean-centred linear system: 2 (xy_mean - xy_i) . p = d_i^2 - mean d^2 - |xy_i|^2 + mean |xy|^2
        sq = np.sum(xy**2, axis=-1)
        mean = lambda a: np.einsum("tl,l...->t...", w, a) / np.maximum(n, 1).reshape(-1, *([1] * (a.ndim - 1)))
        A = 2.0 * (mean(xy)[:, None, :] - xy[None]) * w[..., None]
        b = (d2 - np.sum(w * d2, axis=1, keepdims=True) / np.maximum(n, 1) - sq + mean(sq)[:, None]) * w
        AtA = np.einsum("tli,tlj->tij", A, A)
        ok = (n[:, 0] >= 3) & (np.linalg.matrix_rank(AtA, tol=1e-9) == 2)
        AtA = np.where(ok[:, None, None], AtA, np.eye(2))
        p = np.linalg.solve(AtA, np.einsum("tli,tl->ti", A, b)[..., None])[..., 0]
        r = np.where(ok[:, None], np.column_stack([p, np.full(trials, z)]), problem.room / 2.0)
        r = np.clip(r, 0.0, problem.room)
        R = np.broadcast_to(np.eye(3), (trials, 3, 3)).copy()
        status = np.where(ok, int(Status.SOLVED), int(Status.DEGENERATE))
        return pose_result(r, R, cost=cost(problem, y, r, R), iterations=np.zeros(trials, int), status=status,
                           r_history=r[None] if self.record_history else None,
                           R_history=R[None] if self.record_history else None)
