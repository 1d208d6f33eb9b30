"""The guard of csgp-ml: when to trust a unit's local maximum-likelihood refinement.

A refined point x (from the CSGP anchor mu) is accepted only if every test holds, all computed
from the unit's own measurements and its neighbours' broadcasts, never from the truth:

1. finite: x is a number;
2. in the room: x in the box every estimate lives in (agents/algorithms/box.py);
3. consistent with the Lambertian sets: every link of the unit is in view at x, i.e. x lies in
   each function's quasiconvex region Omega_f (eq. 5.26) and the model of eqs. 5.5-5.6 applies;
4. the cost decreased: C_j(x) <= C_j(mu) (the unit's terms of eq. 5.9, agents/unit_links.py);
5. well-conditioned: the unit's own Fisher block F_j (eq. 5.12) is positive definite with
   condition number <= max_condition, so its links alone fix its position;
6. locally linear (a trust region scaled by the CRLB-like spread): over the region
   x +- region_sigmas * sqrt(lambda_k) v_k spanned by the principal axes of F_j^-1 (the local
   covariance, eq. 5.11 form), the linearised model misses every link's power by at most
   max_nonlinearity noise stds, |alpha(x + delta) - alpha(x) - grad^T delta| / s_f. Where this
   fails, the likelihood is too curved over the unit's own uncertainty for its local maximum to be
   trusted (low SNR), and CSGP's projections are the better estimate (thesis Fig. 5.5: there they
   beat the MLE).

Otherwise the unit keeps mu. A plain distance trust region around mu was tried and dropped: at
high SNR CSGP's bias reaches 9 CRLBs (10 W, seed 1), so any such radius refuses good refinements. Shapes: (trials, rows, ...) as in agents/algorithms/refine.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.algorithms.box import in_box
from agents.unit_links import LinkValues

__all__ = ["GuardOptions", "guard_tests", "guard"]


@dataclass(frozen=True)
class GuardOptions:
    """Thresholds of the guard [choice, docs/csgp-ml.md]."""

    max_condition: float = 1e8  # largest accepted condition number of F_j
    region_sigmas: float = 2.0  # half-width of the linearity region, in principal stds of F_j^-1
    max_nonlinearity: float = 1.0  # largest accepted linearisation error, in noise stds


def guard_tests(
    x: np.ndarray, mu: np.ndarray, at_x: LinkValues, at_mu: LinkValues, nonlinearity: np.ndarray, *,
    room: np.ndarray, opts: GuardOptions = GuardOptions(),
) -> dict[str, np.ndarray]:
    """Each test of the module docstring as a (trials, rows) bool array, keyed by name.

    nonlinearity : (trials, rows) the largest linearisation error over the region, in noise
    stds (``agents.algorithms.refine.nonlinearity``).
    """
    finite = np.all(np.isfinite(x), axis=-1)
    x_safe = np.where(finite[..., None], x, mu)
    info = at_x.information()  # F_j, eq. 5.12
    eig = np.linalg.eigvalsh(np.where(np.isfinite(info), info, 0.0))
    well_conditioned = (eig[..., 0] > 0) & (eig[..., -1] <= opts.max_condition * eig[..., 0])
    return {
        "finite": finite,
        "in_room": in_box(x_safe, room),
        "in_view": np.all(at_x.in_view, axis=-1),
        "cost_decreased": at_x.cost() <= at_mu.cost(),
        "well_conditioned": well_conditioned,
        "locally_linear": nonlinearity <= opts.max_nonlinearity,
    }


def guard(
    x: np.ndarray, mu: np.ndarray, at_x: LinkValues, at_mu: LinkValues, nonlinearity: np.ndarray, *,
    room: np.ndarray, opts: GuardOptions = GuardOptions(),
) -> np.ndarray:
    """(trials, rows) bool: every guard test holds for the refined point x."""
    tests = guard_tests(x, mu, at_x, at_mu, nonlinearity, room=room, opts=opts)
    return np.logical_and.reduce(list(tests.values()))
