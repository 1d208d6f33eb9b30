"""The batched driver of the csgp-ml refinement: rounds of ``refine_step`` over all units.

Schedules as in the engine (agents/batched/engine.py): ``sequential`` updates the units in index order, each
with the latest estimates and covariances of the others (Gauss-Seidel, what the gossip agents
do); ``synchronous`` updates every unit from the previous round's broadcasts (Jacobi). A trial
stops by the delta rule of agents/stopping.py, sum_j ||x_j^(r+1) - x_j^(r)||^2 < delta, or after
max_rounds; finished trials leave the batch, so the result equals a loop over single trials.
Batched over trials with numpy. The result is the ``EstimateResult`` every estimator returns.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agents.algorithms.refine import RefineOptions, local_covariance, refine_step
from agents.sets import with_heights
from agents.stopping import delta_reached, squared_step
from agents.unit_links import UnitLinks, link_values
from anchors.estimators.base import EstimateResult, Status

__all__ = ["run_refinement", "initial_covariances"]


def _positions(links: UnitLinks, z: np.ndarray) -> np.ndarray:
    """(trials, units, 3) m: the broadcast positions, known heights appended in 2-D."""
    return with_heights(z, links.heights)


def initial_covariances(links: UnitLinks, z: np.ndarray, opts: RefineOptions) -> np.ndarray:
    """(trials, units, dim, dim) m^2, F_j^-1 of every unit at z with neighbours known."""
    rows = np.arange(z.shape[1])
    values = link_values(links, rows, z, _positions(links, z), None)
    return local_covariance(values)


def _round(links: UnitLinks, z, mu, cov, room, opts: RefineOptions, explore: bool):
    """One round of every unit in the chosen schedule."""
    n_units = z.shape[1]
    use_cov = cov if opts.neighbour_uncertainty else None
    if opts.schedule == "synchronous":
        rows = np.arange(n_units)
        r = refine_step(links, rows, z, mu, _positions(links, z), use_cov, room=room, opts=opts, explore=explore)
        return r.x, r.cov, r.accepted
    z, cov = z.copy(), cov.copy()
    accepted = np.zeros(z.shape[:2], bool)
    for j in range(n_units):  # Gauss-Seidel: unit j sees the units before it at round r+1
        rows = np.array([j])
        use_cov = cov if opts.neighbour_uncertainty else None
        r = refine_step(links, rows, z[:, rows], mu[:, rows], _positions(links, z), use_cov, room=room, opts=opts,
                        explore=explore)
        z[:, rows], cov[:, rows], accepted[:, rows] = r.x, r.cov, r.accepted
    return z, cov, accepted


def run_refinement(
    links: UnitLinks,
    mu: np.ndarray,
    room: np.ndarray,
    opts: RefineOptions = RefineOptions(),
    *,
    record_history: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> EstimateResult:
    """Refine the anchors mu (trials, units, dim) (the CSGP estimates) until every trial stops.

    room : (dim,) m box. progress(round, trials_still_running) after each round.

    Returns x (trials, units, dim) m; iterations = rounds run (trials,); status DELTA_REACHED or
    MAX_ITERATIONS; residuals (rounds_max,) the average residual per round (Keskin 2018, eq.
    5.103); history (rounds_max + 1, trials, units, dim) if recorded. extras: ``cov`` (trials,
    units, dim, dim) m^2, each unit's F_j^-1 at its estimate; ``accepted`` (trials, units) bool,
    the guard's verdict in the last round.
    """
    if opts.schedule not in ("sequential", "synchronous"):
        raise ValueError(f"schedule must be 'sequential' or 'synchronous', got {opts.schedule!r}")
    mu = np.asarray(mu, dtype=float)
    trials, n_units, dim = mu.shape
    room = np.asarray(room, dtype=float)[:dim]
    z = mu.copy()
    cov = initial_covariances(links, z, opts)
    accepted = np.zeros((trials, n_units), bool)
    rounds = np.zeros(trials, np.int64)
    status = np.full(trials, Status.MAX_ITERATIONS, np.int64)
    residuals = np.zeros(opts.max_rounds)
    history = [z.copy()] if record_history else None
    running = np.arange(trials)
    for n in range(opts.max_rounds):
        if running.size == 0:
            break
        sub = links if running.size == trials else links.take_trials(running)
        z_new, cov_new, acc = _round(sub, z[running], mu[running], cov[running], room, opts, explore=n == 0)
        moved = squared_step(z_new, z[running])
        residuals[n] = np.sum(np.sqrt(moved)) / (trials * n_units)  # eq. 5.103
        z[running], cov[running], accepted[running] = z_new, cov_new, acc
        rounds[running] += 1
        stop = delta_reached(moved, opts.delta)
        status[running[stop]] = Status.DELTA_REACHED
        running = running[~stop]
        if history is not None:
            history.append(z.copy())
        if progress is not None:
            progress(n + 1, running.size)
    n_rounds = int(rounds.max(initial=0))
    return EstimateResult(
        x=z,
        iterations=rounds,
        status=status,
        residuals=residuals[:n_rounds],
        history=None if history is None else np.stack(history),
        extras={"cov": cov, "accepted": accepted},
    )
