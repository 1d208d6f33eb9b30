"""The closed-form DLT initialiser of Shen, Li, Steendam 2020 (Sec. IV, eqs. 30-33).

The receiver is a pinhole camera with centre r and focal length 1: PD j sees the image point
q_j = n_{P,j,0} / [n_{P,j,0}]_3 and the ceiling point q'_j where its axis meets the ceiling z = b3,
with q_j ~ H q'_j, H = R^T [e1, e2, -(r - b3 e3)]. Fixes of the paper's text: the sign of the
second row of Q_i (step 2), row-major M (eq. 31), lambda = tr(T^T M12) / tr(M12^T M12) (step 4),
the ceiling offset b3 and the choice between the solution and its mirror in z = b3 (eq. 33).

q'_j is estimated as the power-weighted centroid of the LEDs that PD j receives best [paper], over
LEDs received above 3 sigma_w with weights clipped at 0 [default]. The DLT needs all LEDs on one
ceiling plane and at least 4 PDs whose points are not collinear; otherwise the trial is flagged
DEGENERATE and falls back to {b/2, I}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem, Status
from anchors.estimators.spo.manifold_ls import cost
from anchors.estimators.pose_result import pose_result

__all__ = ["SpoDlt", "dlt_pose", "ceiling_points", "centre_start"]

_RANK_TOL = 1e-9


def centre_start(problem: PoseProblem, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """The second start {b/2, I} of Shen et al. 2020 (Sec. IV, after the DLT), for every trial."""
    return np.broadcast_to(problem.room / 2.0, (trials, 3)).copy(), np.broadcast_to(np.eye(3), (trials, 3, 3)).copy()


def _rank3(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(trials,) True where the valid rows of points (trials, n, 3) span 3 dimensions."""
    sv = np.linalg.svd(np.where(valid[..., None], points, 0.0), compute_uv=False)
    if sv.shape[-1] < 3:  # fewer than 3 PDs
        return np.zeros(points.shape[0], bool)
    return sv[..., 2] > _RANK_TOL * np.maximum(sv[..., 0], np.finfo(float).tiny)


def dlt_pose(
    q: np.ndarray, q_ceiling: np.ndarray, valid: np.ndarray, ceiling_z: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose (r (trials, 3), R (trials, 3, 3), ok (trials,)) from image and ceiling points.

    q : (pds, 3) image points [q1, q2, 1]; q_ceiling : (trials, pds, 2) m ceiling points (x, y);
    valid : (trials, pds) bool, the PDs whose ceiling point is known.
    """
    trials, pds = valid.shape
    qp = np.concatenate([q_ceiling, np.ones((trials, pds, 1))], axis=-1)  # homogeneous q'_j
    zero = np.zeros_like(qp)
    row1 = np.concatenate([zero, -qp, q[:, 1, None] * qp], axis=-1)  # Q_i row 1
    row2 = np.concatenate([qp, zero, -q[:, 0, None] * qp], axis=-1)  # Q_i row 2 [fix: + q'^T]
    Q = np.where(valid[..., None, None], np.stack([row1, row2], axis=-2), 0.0).reshape(trials, 2 * pds, 9)
    _, sv, Vt = np.linalg.svd(Q, full_matrices=True)
    M = Vt[:, -1, :].reshape(trials, 3, 3)  # eq. 31, row-major
    M12 = M[:, :, :2]
    U, _, Wt = np.linalg.svd(M12, full_matrices=False)
    T = U @ Wt  # nearest matrix with orthonormal columns
    norm2 = np.einsum("tij,tij->t", M12, M12)
    lam = np.einsum("tij,tij->t", T, M12) / np.where(norm2 > 0, norm2, 1.0)  # step 4 [fix]
    R = np.stack([T[:, :, 0], T[:, :, 1], np.cross(T[:, :, 0], T[:, :, 1])], axis=1)  # eq. 30
    top = np.array([0.0, 0.0, ceiling_z])
    Me3 = lam[:, None] * M[:, :, 2]
    r = -np.einsum("tij,tj->ti", R, Me3) + top  # eq. 30
    R_mirror = np.diag([-1.0, -1.0, 1.0]) @ R  # eq. 33
    r_mirror = np.einsum("tij,tj->ti", R_mirror, Me3) + top
    below = r[:, 2] <= ceiling_z
    r, R = np.where(below[:, None], r, r_mirror), np.where(below[:, None, None], R, R_mirror)
    nine = np.concatenate([sv, np.zeros((trials, max(0, 9 - sv.shape[1])))], axis=1)
    unique = nine[:, 7] > _RANK_TOL * np.maximum(nine[:, 0], np.finfo(float).tiny)  # 1-D null space
    ok = (valid.sum(axis=1) >= 4) & _rank3(qp, valid) & _rank3(np.broadcast_to(q, qp.shape), valid) & unique
    ok &= (norm2 > 0) & np.all(np.isfinite(r), axis=1) & np.all(np.isfinite(R), axis=(1, 2))
    return r, R, ok


def ceiling_points(problem: PoseProblem, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(trials, pds, 2) power-weighted LED centroids q'_j and (trials, pds) validity (step 1)."""
    obs = np.where(problem.observed, y, -np.inf)
    best = np.argmax(obs, axis=1)  # j*(i): the PD that receives LED i best
    lit = np.max(obs, axis=1) > 3.0 * problem.sigma_w  # [default] gate at 3 sigma_w
    pick = (np.arange(problem.model.n_pds)[None, :, None] == best[:, None, :]) & lit[:, None, :]
    w = np.where(pick, np.clip(y, 0.0, None), 0.0)
    total = w.sum(axis=-1)
    xy = problem.model.led_position[:, :2]
    centroid = np.einsum("tpl,lk->tpk", w, xy) / np.where(total > 0, total, 1.0)[..., None]
    return centroid, total > 0


@dataclass(frozen=True, kw_only=True)
class SpoDlt(PoseEstimator):
    """Closed-form pose from the strongest PD of each LED (Shen et al. 2020, Sec. IV).

    Parameters
    ----------
    record_history : keep the (one-point) history for plots (the only parameter).
    """

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        r, R, ok = self.solve(y, problem)
        status = np.where(ok, int(Status.SOLVED), int(Status.DEGENERATE))
        return pose_result(r, R, cost=cost(problem, y, r, R), iterations=np.zeros(len(y), int), status=status,
                           r_history=r[None] if self.record_history else None,
                           R_history=R[None] if self.record_history else None)

    @staticmethod
    def solve(y: np.ndarray, problem: PoseProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r, R, ok) per trial; failed trials hold the {b/2, I} start."""
        model, trials = problem.model, len(y)
        r0, R0 = centre_start(problem, trials)
        z = model.led_position[:, 2]
        normal_z = model.pd_normal[:, 2]
        if np.ptp(z) > 1e-9 or not np.any(normal_z > 0):
            return r0, R0, np.zeros(trials, bool)
        q = model.pd_normal / np.where(normal_z > 0, normal_z, 1.0)[:, None]
        q_ceiling, valid = ceiling_points(problem, y)
        valid &= normal_z[None, :] > 0
        r, R, ok = dlt_pose(q, q_ceiling, valid, float(z[0]))
        return np.where(ok[:, None], r, r0), np.where(ok[:, None, None], R, R0), ok
