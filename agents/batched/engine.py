"""The in-process engine: runs CCGP or CSGP over a batch of Monte Carlo trials.

Schedules:
- ``sequential`` (the Gauss-Seidel order of Keskin 2018, Algs. 4-5 as written): units update in index
  order within iteration n, each with the latest estimates, so unit j sees x_i^(n+1) for i < j
  and x_i^(n) for i > j (n^ of eqs. 5.49-5.51).
- ``synchronous`` (Jacobi): every unit updates from the iteration-n estimates of all units.

Stopping rule (agents/stopping.py): a trial stops when sum_j ||x_j^(n+1) - x_j^(n)||^2 < delta,
or at n_max [choice: delta = 1e-10 m^2, n_max = 1000]. Finished trials leave the batch, so the
batch result equals a loop over single trials. The residual of Keskin 2018, eq. 5.103 is
rho_n = (1 / (M N_V)) sum_m ||x^(n,m) - x^(n-1,m)||, with finished trials contributing 0.

Kernels: ``fused`` advances all running trials in one compiled pass (agents.batched.kernel, its
arguments packed into one ``FusedArgs`` record by ``agents.batched.kernel.fused_args``); ``steps``
calls the step functions of agents/algorithms, the reference the fused kernel is tested against
(tests/agents/batched/test_kernel.py). ``fused`` is the default at every batch size, one trial
included: the distributed agents make their own updates with the same compiled code
(``agents.batched.kernel.unit_update``), and only the same arithmetic keeps the two engines equal
over a whole run (CCGP's Armijo tests can decide on rounding, and from there the step functions and
the kernel part by centimetres). Compiling costs ~20 CPU s once per checkout (``make`` does it
while it sets up); numba's cache loads it in ~1.5 s after that.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

from agents.algorithms.steps import STEPS, initial_step_sizes
from agents.batched.interrupts import signals_between_iterations
from agents.sets import LambertianSets
from agents.stopping import delta_reached, squared_step
from anchors.estimators.base import EstimateResult, Status

__all__ = ["EngineOptions", "run_engine"]

@dataclass(frozen=True)
class EngineOptions:
    """Parameters of Algs. 3-5 and the stopping rule [Keskin 2018: lambda0 = 1, xi = 0.5, beta = 1e-3]."""

    algorithm: Literal["csgp", "ccgp"] = "csgp"
    schedule: Literal["sequential", "synchronous"] = "sequential"
    lambda0: float = 1.0
    xi: float = 0.5
    beta: float = 1e-3
    delta: float = 1e-10
    max_iterations: int = 1000
    record_history: bool = False
    kernel: Literal["fused", "steps"] = "fused"  # fused: agents.batched.kernel; steps: the step functions


def _iterate(sets: LambertianSets, z: np.ndarray, lam: np.ndarray, opts: EngineOptions):
    """One iteration n -> n+1 of every unit, in the chosen schedule."""
    step = STEPS[opts.algorithm]
    n_units = z.shape[1]
    if opts.schedule == "synchronous":
        rows = np.arange(n_units)
        r = step(sets, rows, z, sets.full_positions(z), lam, beta=opts.beta, xi=opts.xi)
        return r.x, r.lam, r.projections.sum(axis=-1)
    z_new, lam_new = z.copy(), lam.copy()
    projections = np.zeros(z.shape[0], np.int64)
    for j in range(n_units):  # Gauss-Seidel: unit j sees the units before it at n+1
        rows = np.array([j])
        r = step(sets, rows, z_new[:, rows], sets.full_positions(z_new), lam_new[:, rows], beta=opts.beta, xi=opts.xi)
        z_new[:, rows], lam_new[:, rows] = r.x, r.lam
        projections += r.projections[:, 0]
    return z_new, lam_new, projections


def _advance_steps(sets, z, lam, running, iterations, projections, opts):
    """One iteration of the running trials through the step functions (the reference path).

    Updates z, lam (where finite), iterations and projections in place; returns the squared
    step sum_j ||x_j^(n+1) - x_j^(n)||^2 (0 where not finite) and the finite flags, per running trial.
    """
    sub = sets if running.size == z.shape[0] else sets.take_trials(running)
    z_run, lam_run, proj = _iterate(sub, z[running], lam[running], opts)
    finite = np.all(np.isfinite(z_run), axis=(1, 2))
    delta_sq = np.where(finite, squared_step(z_run, z[running]), 0.0)
    z[running] = np.where(finite[:, None, None], z_run, z[running])
    lam[running] = np.where(finite.reshape((-1,) + (1,) * (lam.ndim - 1)), lam_run, lam[running])
    iterations[running] += 1
    projections[running] += proj
    return delta_sq, finite


def _advance_fused(sets, z, lam, running, iterations, projections, opts):
    """As ``_advance_steps``, in one compiled pass over the running trials (agents.batched.kernel)."""
    from agents.batched.kernel import fused_args, fused_iteration  # numba loads only when the kernel runs

    args = fused_args(sets, z, lam, running, iterations, projections, algorithm=opts.algorithm,
                      schedule=opts.schedule, beta=opts.beta, xi=opts.xi)
    fused_iteration(args)
    return args.delta_sq, args.finite


def run_engine(
    sets: LambertianSets,
    z0: np.ndarray,
    opts: EngineOptions = EngineOptions(),
    *,
    progress: Callable[[int, int], None] | None = None,
) -> EstimateResult:
    """Run the algorithm from z0 (trials, units, dim) until every trial stops.

    progress, if given, is called as progress(iteration, trials_still_running). A
    KeyboardInterrupt ends the run early with the iterates so far (extras["interrupted"]).
    """
    z = np.array(z0, dtype=float, copy=True)
    trials, n_units, dim = z.shape
    if dim != sets.dim or sets.n_trials != trials:
        raise ValueError(f"z0 has shape {z.shape}, the sets expect (trials={sets.n_trials}, units, dim={sets.dim})")
    lam = initial_step_sizes(opts.algorithm, trials, n_units, opts.lambda0)
    iterations = np.zeros(trials, np.int64)
    projections = np.zeros(trials, np.int64)
    status = np.full(trials, Status.MAX_ITERATIONS, np.int64)
    running = np.arange(trials)
    residuals = np.zeros(opts.max_iterations)
    history = [z.copy()] if opts.record_history else None
    step_norms = np.zeros((trials, opts.max_iterations)) if opts.record_history else None

    advance = _advance_fused if opts.kernel == "fused" else _advance_steps
    interrupted = False
    done = 0  # iterations advanced and recorded
    try:
        with signals_between_iterations() as check:  # Ctrl-C lands between iterations, never inside one
            for n in range(opts.max_iterations):
                check()
                if running.size == 0:
                    break
                delta_sq, finite = advance(sets, z, lam, running, iterations, projections, opts)
                residuals[n] = np.sum(np.sqrt(delta_sq)) / (trials * n_units)  # eq. 5.103
                if step_norms is not None:
                    step_norms[running, n] = np.sqrt(delta_sq)
                if history is not None:
                    history.append(z.copy())
                stop = delta_reached(delta_sq, opts.delta)
                status[running[~finite]] = Status.NON_FINITE
                status[running[stop & finite]] = Status.DELTA_REACHED
                running = running[~stop & finite]
                done = n + 1
                if progress is not None:
                    progress(n + 1, running.size)
    except KeyboardInterrupt:  # Ctrl-C: hand back the iterates so far as a valid partial result
        interrupted = True
    residuals = residuals[:done]

    extras = {"interrupted": interrupted}
    if step_norms is not None:
        extras["step_norms"] = step_norms[:, : len(residuals)]
    return EstimateResult(
        x=z,
        iterations=iterations,
        status=status,
        projections=projections,
        residuals=residuals,
        history=None if history is None else np.stack(history[: len(residuals) + 1]),
        extras=extras,
    )
