"""csgp-ml: CSGP (Alg. 5) followed by the guarded local ML refinement of every unit.

Stage 1 is CSGP on the batched engine (robust at low SNR; the caller runs it). Stage 2 starts each
unit at its CSGP estimate and refines it from its own links and the neighbours' broadcasts
(agents/batched/refinement.py), keeping the CSGP estimate wherever the guard refuses the refinement.
Both stages are distributed: a unit only ever reads its own measurements and what its
neighbours broadcast. Both stages return the ``EstimateResult`` every estimator returns; the
csgp-ml record concatenates their iterations, residuals (Keskin 2018, eq. 5.103) and history.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from agents.algorithms.refine import RefineOptions
from agents.batched.refinement import run_refinement
from agents.unit_links import UnitLinks
from anchors.estimators.base import EstimateResult, Status

__all__ = ["refine_csgp"]


def refine_csgp(
    first: EstimateResult,
    links: UnitLinks,
    room: np.ndarray,
    refine: RefineOptions = RefineOptions(),
    *,
    progress: Callable[[int, int], None] | None = None,
) -> EstimateResult:
    """csgp-ml estimates (trials, units, dim) from the CSGP stage's result ``first``.

    links : the incoming-link tables of the measurements CSGP ran on; room : (3,) m box.
    progress(round, running) after each refinement round.

    status is the CSGP stage's, and MAX_ITERATIONS where the refinement used all its rounds.
    extras: ``csgp_x`` (the stage-1 estimates), ``accepted`` (trials, units) the guard's last
    verdicts, ``refine_rounds`` (trials,), ``interrupted``. An interrupted CSGP stage is returned
    as it is; an interrupt in the refinement returns the CSGP estimates, marked interrupted.
    """
    if first.extras.get("interrupted"):
        return first
    try:
        second = run_refinement(links, first.x, room, refine, record_history=first.history is not None,
                                progress=progress)
    except KeyboardInterrupt:  # Ctrl-C in stage 2: the CSGP estimates are a valid partial result
        return replace(first, extras={**first.extras, "interrupted": True})
    status = np.where(
        (first.status == Status.DELTA_REACHED) & ~second.converged, Status.MAX_ITERATIONS, first.status
    )
    history = first.history
    if history is not None and len(second.history) > 1:
        history = np.concatenate([history, second.history[1:]])
    residuals = None if first.residuals is None else np.concatenate([first.residuals, second.residuals])
    return EstimateResult(
        x=second.x,
        iterations=first.iterations + second.iterations,
        status=status,
        projections=first.projections,
        residuals=residuals,
        history=history,
        extras={**first.extras, "csgp_x": first.x, "accepted": second.extras["accepted"],
                "refine_rounds": second.iterations},
    )
