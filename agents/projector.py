"""The gradient projector G_f^lambda (thesis eqs. 5.40-5.41) and the halfspace projection of
Alg. 2 (eqs. 5.42-5.44).

G_f^lambda(x) = x - lambda f+(x) grad f(x) / ||grad f(x)||^2                          (eq. 5.40)

with the convention G = identity when x lies outside f's quasiconvex region Omega_f or f(x) <= 0
(thesis Sec. 5.3). ``projection_direction`` returns the part multiplied by lambda, so that
G = x - lambda * direction; a zero gradient gives a zero direction, never NaN.
"""

from __future__ import annotations

import numpy as np

__all__ = ["projection_direction", "project_halfspaces"]


def projection_direction(g: np.ndarray, grad: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(..., dim) f+ grad f / ||grad f||^2 where ``active``, else 0 (eq. 5.40)."""
    norm2 = np.einsum("...i,...i->...", grad, grad)
    use = active & (norm2 > 0.0) & (g > 0.0)
    coef = np.where(use, g / np.where(use, norm2, 1.0), 0.0)
    return coef[..., None] * grad


def project_halfspaces(
    z: np.ndarray, a: np.ndarray, b: np.ndarray, *, tol: float = 1e-12, max_sweeps: int = 100
) -> np.ndarray:
    """Alg. 2: cyclic projections of z onto the intersection of halfspaces a.z <= b.

    z : (trials, rows, dim); a : (rows, funcs, dim); b : (rows, funcs) (inf marks no halfspace).
    P_H(z) = z - max(0, a.z - b) a / ||a||^2 for each halfspace in turn (eq. 5.44); a sweep over
    all halfspaces repeats until it moves z by less than ``tol`` (squared) [vlpnet's choice:
    1e-12, at most 100 sweeps]. A point already inside is returned unchanged (the usual case:
    in the thesis network the halfspaces cover the room almost entirely).
    """
    norm2 = np.einsum("rfi,rfi->rf", a, a)
    has = np.isfinite(b) & (norm2 > 0.0)
    inv_norm2 = np.where(has, 1.0 / np.where(has, norm2, 1.0), 0.0)
    b_safe = np.where(has, b, 0.0)

    def violation(z):
        return np.where(has, np.einsum("trd,rfd->trf", z, a) - b_safe, -np.inf)

    if not np.any(violation(z) > 0.0):
        return z
    z = z.copy()
    for _ in range(max_sweeps):
        start = z.copy()
        for f in range(a.shape[1]):  # cyclic order is the algorithm; each step is batched
            excess = np.einsum("trd,rd->tr", z, a[:, f]) - b_safe[:, f]
            move = np.where(has[:, f], np.maximum(excess, 0.0) * inv_norm2[:, f], 0.0)
            z -= move[..., None] * a[:, f]
        if np.all(np.einsum("trd,trd->tr", z - start, z - start) < tol):
            break
    return z
