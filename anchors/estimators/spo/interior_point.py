"""The interior-point method on SO(3) x R^3 with the room box (Shen, Li, Steendam 2020, eqs. 16-22,
Algorithm 1).

The box 0 < r < b is c(r) = [r; b - r] = s, s > 0 (eq. 16), with A = [[I, 0], [-I, 0]] (eq. 18).
With f = -L = ||y - h||^2 / (2 sigma^2), g = J^T (h - y) / sigma^2 and H = J^T J / sigma^2 (the
consistent signs and scale [fix: the paper's text mixes the signs of L and f]) each inner iteration solves

    [ H    A^T       ] [ Delta_Theta ]   [ A^T z - g       ]
    [ A   -Z^-1 S    ] [ -Delta_z    ] = [ mu Z^-1 1 - c   ]                      (eq. 17a)
    Delta_s = Z^-1 (mu 1 - Z s - S Delta_z)                                        (eq. 17b)

with the fraction-to-boundary step lengths of eq. 19 (tau = 0.995, ||alpha Delta_R|| <= c_R pi,
[default] c_R = tau; the literal (1 - tau) is an option), backtracking on the merit
m = f - mu sum log s + iota ||c - s||_1 (eq. 21, iota = 10 max(1, ||z||_inf)), the update of eq. 20,
and the KKT error eps = max(||A^T z - g||, ||S z - mu 1||, ||c - s||) (eq. 22). [defaults]
mu0 = 1, mu <- 0.2 mu, inner tolerance max(1e-6, mu), 20 outer x 50 inner iterations, stop
once mu < 1e-9; every inner iteration counts as one iteration. Runs from the DLT and {b/2, I} (and
the yaw starts of ``spo_starts``) and keeps the best end per trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem, Status
from anchors.estimators.constraints import Interval, Optional
from anchors.estimators.spo.manifold_ls import cost, line_search, stacked_jacobian
from anchors.estimators.pose_result import flag_degenerate, pose_result
from anchors.estimators.spo.starts import keep_better, starts
from channel.pose.receiver import retract

__all__ = ["SpoInteriorPoint"]

_A = np.block([[np.eye(3), np.zeros((3, 3))], [-np.eye(3), np.zeros((3, 3))]])  # eq. 18


@dataclass
class _State:
    r: np.ndarray
    R: np.ndarray
    s: np.ndarray
    z: np.ndarray


def _box(r: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.concatenate([r, b - r], axis=-1)  # c(r), eq. 16


def _fraction_to_boundary(v: np.ndarray, dv: np.ndarray, tau: float) -> np.ndarray:
    """(trials,) max alpha in (0, 1] with v + alpha dv >= (1 - tau) v (eq. 19)."""
    ratio = np.where(dv < 0, -tau * v / np.where(dv < 0, dv, -1.0), np.inf)
    return np.minimum(1.0, ratio.min(axis=-1))


@dataclass(frozen=True, kw_only=True)
class SpoInteriorPoint(PoseEstimator):
    """Joint position and rotation by the barrier interior-point method of Algorithm 1.

    Parameters
    ----------
    mu0, mu_decay, mu_min : barrier parameter, its decay sigma and the final value.
    tau : fraction to the boundary.
    rotation_cap : c_R of eq. 19a (None: tau; the literal text reads 1 - tau).
    tol : KKT tolerance eps_TOL.
    max_outer, max_inner : I_max, J_max.
    halvings : backtracking halvings on the merit.
    yaw_starts : centre starts {b/2, R_z(2 pi k / n)} beside the DLT (1: the paper's {b/2, I}).
    record_history : keep per-iteration positions and rotations.
    """

    mu0: float = 1.0
    mu_decay: float = 0.2
    mu_min: float = 1e-9
    tau: float = 0.995
    rotation_cap: float | None = None
    tol: float = 1e-6
    max_outer: int = 20
    max_inner: int = 50
    halvings: int = 30
    yaw_starts: int = 2

    PARAMETER_CONSTRAINTS = {
        "mu0": Interval(float, 0, None),
        "mu_decay": Interval(float, 0, None),
        "mu_min": Interval(float, 0, None),
        "tau": Interval(float, 0, None),
        "rotation_cap": Optional(Interval(float, 0, None)),
        "tol": Interval(float, 0, None),
        "max_outer": Interval(int, 1, None),
        "max_inner": Interval(int, 1, None),
        "halvings": Interval(int, 0, None),
        "yaw_starts": Interval(int, 1, None),
    }

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        r0, R0, yy = starts(y, problem, self.yaw_starts)
        r2, R2, f2, it2, st2, hr, hR = self._solve(problem, yy, r0, R0)
        n = len(y)
        r, R, f, it, st = keep_better(f2, n, r2, R2, f2, it2, st2)
        hist = keep_better(f2, n, hr, hR, axis=1) if self.record_history else (None, None)
        return pose_result(r, R, cost=f, iterations=it, status=flag_degenerate(st, problem, y, 6),
                           r_history=hist[0], R_history=hist[1])

    def _solve(self, problem: PoseProblem, y: np.ndarray, r0: np.ndarray, R0: np.ndarray):
        b, sig2, tau = problem.room, problem.sigma_w**2, self.tau
        cap = (tau if self.rotation_cap is None else self.rotation_cap) * np.pi
        trials = len(y)
        r = np.clip(r0, 1e-3 * b, b - 1e-3 * b)
        st = _State(r, np.array(R0, float), _box(r, b), np.zeros((trials, 6)))
        mu = self.mu0
        st.z = mu / st.s
        iterations = np.zeros(trials, int)
        failed = np.zeros(trials, bool)
        converged = np.zeros(trials, bool)
        hist_r, hist_R = [st.r.copy()], [st.R.copy()]
        for _ in range(self.max_outer):
            active = ~failed
            stuck = np.zeros(trials, bool)  # no merit decrease along the Newton step: stationary to round-off
            for _ in range(self.max_inner):
                res, jac = stacked_jacobian(problem, y, st.r, st.R)
                g = np.einsum("tmi,tm->ti", jac, res) / sig2
                H = np.einsum("tmi,tmj->tij", jac, jac) / sig2
                c = _box(st.r, b)
                eps = np.maximum.reduce([np.linalg.norm(st.z @ _A - g, axis=-1),  # eq. 22
                                         np.linalg.norm(st.s * st.z - mu, axis=-1),
                                         np.linalg.norm(c - st.s, axis=-1)])
                converged = eps <= max(self.tol, mu)
                active &= ~converged
                if not active.any():
                    break
                step = self._newton_step(H, g, c, st, mu)
                if step is None:
                    failed |= active
                    break
                d_theta, dz, ds = step
                d_rot = np.linalg.norm(d_theta[:, 3:], axis=-1)
                a_s = np.minimum(_fraction_to_boundary(st.s, ds, tau), cap / np.where(d_rot > 0, d_rot, np.inf))
                a_z = _fraction_to_boundary(st.z, dz, tau)  # eq. 19
                iota = 10.0 * np.maximum(1.0, np.abs(st.z).max(axis=-1))

                def merit(idx, alphas):  # eq. 21
                    rc, Rc = retract(st.r[idx, None], st.R[idx, None], alphas[..., None] * d_theta[idx, None])
                    sc = st.s[idx, None] + alphas[..., None] * ds[idx, None]
                    with np.errstate(invalid="ignore", divide="ignore"):
                        barrier = np.sum(np.log(sc), axis=-1)
                    gap = np.abs(_box(rc, b) - sc).sum(axis=-1)
                    return cost(problem, y[idx, None], rc, Rc) - mu * barrier + iota[idx, None] * gap

                base = merit(np.arange(trials), np.zeros((trials, 1)))[:, 0]
                a_s = line_search(merit, base, a_s, self.halvings, active)
                stalled = active & (a_s == 0)
                move = active & ~stalled
                r_new, R_new = retract(st.r, st.R, a_s[:, None] * d_theta)  # eq. 20
                st.r = np.where(move[:, None], r_new, st.r)
                st.R = np.where(move[:, None, None], R_new, st.R)
                st.s = np.where(move[:, None], st.s + a_s[:, None] * ds, st.s)
                st.z = np.where(move[:, None], st.z + a_z[:, None] * dz, st.z)
                iterations += active
                stuck |= stalled
                active &= ~stalled
                if self.record_history:
                    hist_r.append(st.r.copy())
                    hist_R.append(st.R.copy())
            mu *= self.mu_decay
            if mu < self.mu_min:
                break
        f = cost(problem, y, st.r, st.R)
        bad = failed | ~np.isfinite(f)
        status = np.where(bad, int(Status.NON_FINITE),
                          np.where(converged | stuck, int(Status.DELTA_REACHED), int(Status.MAX_ITERATIONS)))
        r_out = np.where(bad[:, None], r0, st.r)
        R_out = np.where(bad[:, None, None], R0, st.R)
        f = np.where(bad, cost(problem, y, r0, R0), f)
        hr = np.stack(hist_r) if self.record_history else None
        hR = np.stack(hist_R) if self.record_history else None
        return r_out, R_out, f, iterations, status, hr, hR

    @staticmethod
    def _newton_step(H, g, c, st: _State, mu: float):
        """(Delta_Theta, Delta_z, Delta_s) of eq. 17, or None if the system is not finite."""
        trials = len(g)
        reg = 1e-12 * np.maximum(np.einsum("tii->t", H), 1e-300)[:, None, None] * np.eye(6)
        K = np.zeros((trials, 12, 12))
        K[:, :6, :6] = H + reg
        K[:, :6, 6:] = _A.T
        K[:, 6:, :6] = _A
        K[:, 6:, 6:] = -np.einsum("ti,ij->tij", st.s / st.z, np.eye(6))
        rhs = np.concatenate([st.z @ _A - g, mu / st.z - c], axis=-1)  # eq. 17a
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(rhs))):
            return None
        sol = np.linalg.solve(K, rhs[..., None])[..., 0]
        dz = -sol[:, 6:]
        ds = (mu - st.z * st.s - st.s * dz) / st.z  # eq. 17b
        return sol[:, :6], dz, ds
