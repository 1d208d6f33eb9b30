"""Lambertian line-of-sight gain (thesis eqs. 5.5-5.6) and its gradient (eqs. 5.104-5.105).

For a link from an LED at t with normal n_T (order m, power P_T) to a PD at r with normal n_R
(area A), with d = r - t pointing from the LED to the PD:

    alpha = (m+1) P_T A / (2 pi) * (d.n_T)^m (-d.n_R) / ||d||^(m+3)            (eqs. 5.5-5.6)

The thesis writes the constant as -(m+1)/(2 pi) with (d.n_R) < 0; we write -d.n_R so that alpha
> 0 for a link in view. A link out of view (d.n_T <= 0 or d.n_R >= 0) carries no light: alpha = 0
and its gradient is 0 (both FOVs are 90 degrees, LOS only). Everything broadcasts over leading
axes, so one call covers trials x links.
"""

from __future__ import annotations

import numpy as np

__all__ = ["los_gain", "los_gain_gradient"]


def _terms(d, n_t, n_r, order):
    dist2 = np.einsum("...i,...i->...", d, d)
    dist = np.sqrt(dist2)
    cos_t = np.einsum("...i,...i->...", d, n_t)  # d^T n_T
    cos_r = -np.einsum("...i,...i->...", d, n_r)  # -d^T n_R
    in_view = (cos_t > 0.0) & (cos_r > 0.0) & (dist > 0.0)
    safe_dist = np.where(in_view, dist, 1.0)
    return dist2, safe_dist, np.where(in_view, cos_t, 0.0), np.where(in_view, cos_r, 0.0), in_view


def los_gain(
    d: np.ndarray, n_t: np.ndarray, n_r: np.ndarray, order, power_w, area_m2
) -> np.ndarray:
    """Received optical power alpha (W) for LED-to-PD vectors d (..., 3) m (eqs. 5.5-5.6).

    n_t, n_r : (..., 3) unit normals; order, power_w, area_m2 broadcast against d[..., 0].
    """
    _, dist, cos_t, cos_r, in_view = _terms(d, n_t, n_r, order)
    c = (order + 1.0) * power_w * area_m2 / (2.0 * np.pi)
    alpha = c * cos_t**order * cos_r / dist ** (order + 3.0)  # eq. 5.6
    return np.where(in_view, alpha, 0.0)


def los_gain_gradient(
    d: np.ndarray, n_t: np.ndarray, n_r: np.ndarray, order, power_w, area_m2
) -> np.ndarray:
    """Gradient of alpha w.r.t. d, shape (..., 3) W/m (eqs. 5.104-5.105).

    The gradient w.r.t. the receiver position is +grad, w.r.t. the transmitter position -grad.
    """
    _, dist, cos_t, cos_r, in_view = _terms(d, n_t, n_r, order)
    c = (order + 1.0) * power_w * area_m2 / (2.0 * np.pi)
    m = np.asarray(order, dtype=float)[..., None]
    scale = (c / dist ** (order + 3.0))[..., None]
    ct, cr, r2 = cos_t[..., None], cos_r[..., None], (dist**2)[..., None]
    # d/dd of (d.n_T)^m (-d.n_R) ||d||^-(m+3), term by term as in eqs. 5.104-5.105
    grad = scale * (
        m * ct ** (m - 1.0) * cr * n_t  # from (d.n_T)^m
        - ct**m * n_r  # from -d.n_R
        - (m + 3.0) * ct**m * cr * d / r2  # from ||d||^-(m+3)
    )
    return np.where(in_view[..., None], grad, 0.0)
