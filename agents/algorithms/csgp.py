"""Alg. 5: cooperative simultaneous gradient projections (CSGP), thesis eqs. 5.55-5.59.

One update of unit j from its local view (x~ = P_Gamma_j(x_j^(n)), functions at x~):

    S_j = {f in F_j : x~ in Omega_f}                                             (eq. 5.59)
    lambda_j = J(F~_j U S_j, lambda_j^prev, beta, xi, x~)                          (eq. 5.58)
    x_j^(n+1) = sum_f kappa_f G_f^{lambda_j}(x~),  kappa_f = 1 / N_j               (eqs. 5.56-5.57)

G_f is the identity when f(x~) <= 0 or f is not in S_j, so the update is
x~ - (lambda_j / N_j) sum_active f+ grad f / ||grad f||^2. N_j counts all of unit j's functions
over all links, active or not [vlpnet's choice: eq. 5.57 leaves the weights open, so equal ones].
"""

from __future__ import annotations

import numpy as np

from agents.algorithms.armijo import armijo_step_size
from agents.algorithms.local_view import local_view
from agents.algorithms.step import StepResult
from agents.projector import projection_direction
from agents.sets import LambertianSets

__all__ = ["csgp_step"]


def csgp_step(
    sets: LambertianSets,
    rows: np.ndarray,
    z_rows: np.ndarray,
    positions: np.ndarray,
    lam: np.ndarray,
    *,
    beta: float,
    xi: float,
) -> StepResult:
    """Update units ``rows`` from z_rows (trials, rows, dim) with step sizes lam (trials, rows)."""
    view = local_view(sets, rows, z_rows, positions)
    v = view.values
    active = sets.valid[rows] & v.in_omega & (v.g > 0.0)  # F~_j U S_j with f > 0 (eq. 5.59)
    direction = projection_direction(v.g, v.grad, active)  # eq. 5.40
    lam_new, evals = armijo_step_size(view.g_at, view.x, v.g, direction, active, lam, beta=beta, xi=xi)
    n_funcs = np.maximum(np.count_nonzero(sets.valid[rows], axis=-1), 1)  # N_j (eq. 5.57)
    x_new = view.x - (lam_new / n_funcs)[..., None] * direction.sum(axis=-2)  # eq. 5.56
    return StepResult(x=x_new, lam=lam_new, projections=evals + np.count_nonzero(active, axis=-1))
