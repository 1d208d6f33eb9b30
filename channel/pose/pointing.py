"""A single PD with an unknown pointing direction: h(x, u) and its gradient (Zhou 2018).

Zhou, Lau, Chen, Cao, "Simultaneous Positioning and Orientating (SPAO) for Visible Light
Communications: Algorithm Design and Performance Analysis", IEEE TVT 67(12), 2018 (Secs. II-III).
The state is alpha = [x; u] in R^6 with u the PD axis, over-parameterised: only u / ||u|| enters the
model (eq. 6), so the gain is that of ``channel.pose.receiver`` for one PD at the centroid with
world normal u / ||u||. A candidate outside the FOV gets h = 0 [vlpnet's choice: the clipped,
physical form; eq. 6 goes negative there].

Gradients (eqs. 63, 65; the paper's signs are those of -h): grad_x h = dh/dv and
grad_u h = (I - u u^T) dh/dn / ||u||, so grad_u h is orthogonal to u and the Fisher information
of eq. 36 has the null vector [0; u] (rank 5).
"""

from __future__ import annotations

import numpy as np

from channel.pose.receiver import PoseModel, gain_partials

__all__ = ["pointing_gains", "pointing_jacobian", "check_pointing_model"]


def check_pointing_model(model: PoseModel) -> None:
    """Raise ValueError unless the receiver is one PD at its centroid (the Zhou 2018 model)."""
    if model.n_pds != 1 or np.linalg.norm(model.pd_offset) > 1e-12:
        raise ValueError(f"the pointing model needs one PD at the receiver centroid, got {model.n_pds} PD(s)")


def _evaluate(model: PoseModel, x: np.ndarray, u: np.ndarray, gradients: bool = True):
    x, u = np.asarray(x, float), np.asarray(u, float)
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    n = u / np.where(norm > 0, norm, 1.0)
    v = x[..., None, None, :] - model.led_position  # (..., 1, leds, 3): x_R - p_m
    h, g_v, g_n = gain_partials(model, v, n[..., None, None, :], gradients=gradients)
    if not gradients:
        return h[..., 0, :], None, None, n, norm
    return h[..., 0, :], g_v[..., 0, :, :], g_n[..., 0, :, :], n, norm


def pointing_gains(model: PoseModel, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(..., leds) W noiseless RSS at positions x (..., 3) m with PD axes u (..., 3) (eq. 6)."""
    return _evaluate(model, x, u, gradients=False)[0]


def pointing_jacobian(model: PoseModel, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gains (..., leds) W and Jacobian (..., leds, 6) = [grad_x h, grad_u h] (eqs. 63, 65)."""
    h, g_v, g_n, n, norm = _evaluate(model, x, u)
    n = n[..., None, :]
    grad_u = (g_n - np.einsum("...i,...i->...", g_n, n)[..., None] * n) / norm[..., None, :]  # eq. 65: V y / ||u||
    return h, np.concatenate([g_v, grad_u], axis=-1)  # eq. 63 for grad_x
