"""Guarded local maximum-likelihood refinement of each unit's own position (the "-ml" of csgp-ml).

One round of unit j, from its current estimate z and its anchor mu (its CSGP estimate), with the
other units' latest broadcast positions held fixed (block-coordinate descent on eq. 5.9):

    C_j(x) = sum_f s_f^-2 (P^_f - alpha_f(x))^2                        (unit j's terms of eq. 5.9)
    F_j = sum_f s_f^-2 grad_f grad_f^T                                  (eq. 5.12, unit j's block)
    delta = F_j^-1 sum_f s_f^-2 r_f grad_f                              (Gauss-Newton on C_j)
    z <- z + t delta,  t = relaxation, relaxation/2, ...: the first t that lowers C_j in the room

C_j and its terms are in agents/unit_links.py: with ``outgoing_links`` the unit also uses the
links from its own LED into its neighbours' PDs, whose RSS the neighbours broadcast; then every
link of eq. 5.9 is used by both of its ends and the rounds descend the joint eq. 5.9 cost, so
their fixed point is a stationary point of the cooperative MLE. Without it, each unit uses only
its own measurements; its fixed point is not the MLE and, at 1 W, stays 1.3x above the
cooperative CRLB (docs/csgp-ml.md). relaxation > 1 over-relaxes the block updates (SOR): the
strong cooperative links couple the units, and plain Gauss-Seidel rounds converge slowly. The
synchronous (Jacobi) schedule is damped instead (jacobi_damping < 1): with coupling this strong,
the Jacobi iteration matrix has eigenvalues near -1, and any over-relaxation diverges.

In the first round a unit may first jump to the best point of a grid over the room
(agents/algorithms/grid_start.py) where that beats its CSGP estimate. The guard
(agents/algorithms/refine_guard.py) then accepts the round's result or puts the unit back on mu.
The unit broadcasts its estimate and cov = F_j^-1 at it. Everything is batched over (trials, rows): one code path
serves one agent (rows = [j], trials = 1) and the Monte Carlo driver (agents/batched/refinement.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from agents.algorithms.box import in_box
from agents.algorithms.grid_start import grid_start
from agents.algorithms.refine_guard import GuardOptions, guard
from agents.unit_links import LinkValues, UnitLinks, link_values

__all__ = ["RefineOptions", "RefineStep", "refine_step", "gauss_newton_step", "local_covariance", "nonlinearity"]


@dataclass(frozen=True)
class RefineOptions:
    """Parameters of the refinement [choice, chosen on seed 1 and checked on seed 2; docs/csgp-ml.md]."""

    outgoing_links: bool = True  # also use the links from the unit's LEDs, as its neighbours broadcast them
    inner_iterations: int = 1  # Gauss-Newton steps per unit and round
    relaxation: float = 1.5  # sequential: first step length tried (> 1 over-relaxes the block updates)
    jacobi_damping: float = 0.7  # synchronous: first step length tried (over-relaxed Jacobi diverges here)
    backtracks: int = 10  # step halvings before a Gauss-Newton step is given up
    max_rounds: int = 150  # rounds over all units
    delta: float = 1e-12  # m^2, stop when sum_j ||x_j^(r+1) - x_j^(r)||^2 < delta
    schedule: Literal["sequential", "synchronous"] = "sequential"  # as in the engine (thesis Remark 2)
    grid_step_m: float | None = 0.25  # first round: start from the best point of a grid of this pitch (None: off)
    neighbour_uncertainty: bool = False  # inflate cooperative links by the neighbours' covariances
    guard: GuardOptions = GuardOptions()


@dataclass(frozen=True, eq=False)
class RefineStep:
    """The result of one round of a set of units."""

    x: np.ndarray  # (trials, rows, dim) guarded estimates
    cov: np.ndarray  # (trials, rows, dim, dim) m^2, F_j^-1 at x (broadcast to the neighbours)
    accepted: np.ndarray  # (trials, rows) bool: the guard kept the refinement


def local_covariance(values: LinkValues) -> np.ndarray:
    """(trials, rows, dim, dim) m^2, F_j^-1 (the unit's CRLB-like covariance, eq. 5.11 form);
    the pseudo-inverse where F_j is singular."""
    return np.linalg.pinv(values.information(), hermitian=True)


def gauss_newton_step(links: UnitLinks, rows, z, positions, cov, room, opts: RefineOptions) -> np.ndarray:
    """``inner_iterations`` backtracking Gauss-Newton steps on C_j, batched over (trials, rows)."""
    eye = np.eye(z.shape[-1])
    for _ in range(opts.inner_iterations):
        v = link_values(links, rows, z, positions, cov)
        cost = v.cost()
        h = v.information()
        trace = np.trace(h, axis1=-2, axis2=-1)[..., None, None]
        blind = ~(trace > 0)  # no link in view at z: no information, no step (not a singular solve)
        h = np.where(blind, eye, h + 1e-12 * trace * eye)  # the ridge keeps F_j invertible
        rhs = np.einsum("trf,trf,trfi->tri", v.weight, v.residual, v.grad)
        rhs = np.where(blind[..., 0], 0.0, rhs)
        step = np.linalg.solve(h, rhs[..., None])[..., 0]  # Gauss-Newton on C_j
        step = np.where(np.isfinite(step), step, 0.0)
        t = np.full(z.shape[:-1], opts.relaxation if opts.schedule == "sequential" else opts.jacobi_damping)
        pending = np.any(step != 0.0, axis=-1)
        new = z.copy()
        for _ in range(opts.backtracks):
            if not pending.any():
                break
            trial = z + t[..., None] * step
            at_trial = link_values(links, rows, trial, positions, cov, with_grad=False)
            ok = in_box(trial, room) & (at_trial.cost() < cost)
            take = pending & ok
            new[take] = trial[take]
            pending &= ~ok
            t = np.where(pending, 0.5 * t, t)
        z = new
    return z


def nonlinearity(
    links: UnitLinks, rows: np.ndarray, x: np.ndarray, positions: np.ndarray, cov: np.ndarray | None,
    at_x: LinkValues, own_cov: np.ndarray, region_sigmas: float,
) -> np.ndarray:
    """(trials, rows) max over links and the 2 dim points x +- region_sigmas sqrt(lambda_k) v_k of
    |alpha(x + delta) - alpha(x) - grad^T delta| / s_f: the linearisation error in noise stds.

    own_cov : (trials, rows, dim, dim) m^2, the unit's F_j^-1 at x (principal axes lambda_k, v_k).
    """
    lam, vec = np.linalg.eigh(np.where(np.isfinite(own_cov), own_cov, 0.0))
    axes = region_sigmas * np.sqrt(np.maximum(lam, 0.0))[..., None, :] * vec  # columns: the principal axes
    deltas = np.concatenate([np.moveaxis(axes, -1, 0), -np.moveaxis(axes, -1, 0)])  # (2 dim, trials, rows, dim)
    n, trials = deltas.shape[0], x.shape[0]
    tiled = links.take_trials(np.tile(np.arange(trials), n))  # all 2 dim points in one batched evaluation
    stack = lambda a: None if a is None else np.concatenate([a] * n)  # noqa: E731
    moved = link_values(tiled, rows, stack(x) + deltas.reshape(n * trials, *x.shape[1:]), stack(positions),
                        stack(cov), with_grad=False)
    alpha = links.p_hat[:, rows] - at_x.residual
    linear = alpha + np.einsum("trfi,ntri->ntrf", at_x.grad, deltas)
    actual = links.p_hat[:, rows] - moved.residual.reshape(n, trials, *alpha.shape[1:])
    miss = np.max(np.abs(actual - linear) * np.sqrt(at_x.weight), axis=(0, -1))
    return np.where(np.isfinite(miss), miss, np.inf)


def refine_step(
    links: UnitLinks,
    rows: np.ndarray,
    z_rows: np.ndarray,
    mu_rows: np.ndarray,
    positions: np.ndarray,
    cov: np.ndarray | None,
    *,
    room: np.ndarray,
    opts: RefineOptions = RefineOptions(),
    explore: bool = False,
) -> RefineStep:
    """One guarded refinement round of units ``rows``.

    z_rows, mu_rows : (trials, rows, dim) m, the current estimates and the CSGP anchors.
    positions : (trials, units, 3) m, the latest broadcast positions of every unit.
    cov : (trials, units, dim, dim) m^2 broadcast covariances, or None (neighbours known).
    room : (dim,) m, the box [0, room] the estimates must stay in, or (2, dim) [lo, hi] (agents/algorithms/box.py).
    explore : first round: jump to the best grid point first where it beats z (grid_start.py).
    """
    room = np.asarray(room, dtype=float)
    if explore and opts.grid_step_m is not None:
        z_rows = grid_start(links, rows, z_rows, positions, cov, room=room, step_m=opts.grid_step_m)
    candidate = gauss_newton_step(links, rows, z_rows, positions, cov, room, opts)
    at_candidate = link_values(links, rows, candidate, positions, cov)
    at_anchor = link_values(links, rows, mu_rows, positions, cov)
    cov_candidate = local_covariance(at_candidate)
    curved = nonlinearity(links, rows, candidate, positions, cov, at_candidate, cov_candidate, opts.guard.region_sigmas)
    accepted = guard(candidate, mu_rows, at_candidate, at_anchor, curved, room=room, opts=opts.guard)
    x = np.where(accepted[..., None], candidate, mu_rows)
    cov_new = np.where(accepted[..., None, None], cov_candidate, local_covariance(at_anchor))
    return RefineStep(x=x, cov=cov_new, accepted=accepted)
