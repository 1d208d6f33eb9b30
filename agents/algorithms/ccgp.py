"""Alg. 4: cooperative cyclic gradient projections (CCGP), thesis eqs. 5.47-5.54.

One update of unit j from its local view (x~ = P_Gamma_j(x_j^(n)), functions at x~):

    (k_nc, l_nc) = argmax over ceiling functions of g~(x~)                        (eq. 5.48)
    (k_c, i_c, l_c) = argmax over cooperative functions with x~ in Omega_f        (eqs. 5.49-5.51)
    lambda_nc = J({g_nc}, ...), lambda_c = J({g_c}, ...) (lambda_c kept if none)   (eqs. 5.53-5.54)
    x_j^(n+1) = th_nc G_{g_nc}^{lambda_nc}(x~) + th_c G_{g_c}^{lambda_c}(x~)        (eq. 5.52)

The argmax runs over function values, negative ones included (ties -> first); a winner <= 0 has
G = identity. [vlpnet's choice: eq. 5.52 leaves the weights open, so equal ones] th_nc = th_c = 1/2
when the unit has both kinds of functions, 1 for the only kind it has (so non-cooperative runs use
x^(n+1) = G_nc(x~)).
"""

from __future__ import annotations

import numpy as np

from agents.algorithms.armijo import armijo_step_size
from agents.algorithms.local_view import local_view
from agents.algorithms.step import StepResult
from agents.projector import projection_direction
from agents.sets import LambertianSets

__all__ = ["ccgp_step"]


def _argmax_mask(g: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """One-hot (trials, rows, funcs) of the largest g among candidates (first on ties)."""
    scores = np.where(candidates, g, -np.inf)
    best = np.argmax(scores, axis=-1)
    mask = np.zeros(scores.shape, dtype=bool)
    np.put_along_axis(mask, best[..., None], True, axis=-1)
    return mask & candidates


def ccgp_step(
    sets: LambertianSets,
    rows: np.ndarray,
    z_rows: np.ndarray,
    positions: np.ndarray,
    lam: np.ndarray,
    *,
    beta: float,
    xi: float,
) -> StepResult:
    """Update units ``rows`` from z_rows (trials, rows, dim); lam (trials, rows, 2) = [nc, c]."""
    view = local_view(sets, rows, z_rows, positions)
    v = view.values
    valid, coop = sets.valid[rows], sets.coop[rows]
    chosen_nc = _argmax_mask(v.g, valid & ~coop)  # eq. 5.48
    chosen_c = _argmax_mask(v.g, valid & coop & v.in_omega)  # eqs. 5.49-5.51
    x_new, lam_new, projections = view.x, np.array(lam, copy=True), 0
    has_nc = np.any(valid & ~coop, axis=-1)
    has_c = np.any(valid & coop, axis=-1)
    theta = 1.0 / np.maximum(has_nc.astype(int) + has_c.astype(int), 1)  # [choice] equal weights
    for group, chosen in enumerate((chosen_nc, chosen_c)):
        active = chosen & v.in_omega & (v.g > 0.0)
        direction = projection_direction(v.g, v.grad, active)
        lam_g, evals = armijo_step_size(
            view.g_at, view.x, v.g, direction, active, lam[..., group], beta=beta, xi=xi
        )  # eqs. 5.53-5.54
        lam_new[..., group] = lam_g
        x_new = x_new - (theta * lam_g)[..., None] * direction.sum(axis=-2)  # eq. 5.52
        projections = projections + evals + np.count_nonzero(active, axis=-1)
    return StepResult(x=x_new, lam=lam_new, projections=projections)
