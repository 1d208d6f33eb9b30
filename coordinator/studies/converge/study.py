"""Convergence testing under noise models: every algorithm x noise model x cooperation mode on a
fixed iteration budget with the delta rule off, as in the thesis' residual curves (Figs. 5.6 and
5.8, over a fixed 300 iterations [vlpnet's choice]), each trial classified by
``agents.convergence.classify_runs``.

Orchestration only (no files): ``coordinator.studies.converge.outputs`` writes the results.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from agents.convergence import Convergence, ConvergenceReport, classify_runs
from anchors.estimators.base import Status
from coordinator.run.runner import RunSpec, run_local
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import Scenario, scenario_from_dict
from coordinator.scenario.schema import noise_model_fields

__all__ = ["ConvergeSpec", "ConvergenceCase", "noise_variant", "run_study", "DELTA_OFF"]

# The smallest positive squared step the delta rule can test against: only an exactly zero step
# (CSGP-nc does reach one) stops a trial, and a stopped trial's later steps are zero anyway.
DELTA_OFF = float(np.finfo(float).tiny)


@dataclass(frozen=True)
class ConvergeSpec:
    """What to run: the cases are noises x algorithms x cooperation, in that nesting order."""

    noises: tuple[str, ...] = ("gaussian", "exponential")
    algorithms: tuple[str, ...] = ("csgp", "ccgp")
    cooperation: tuple[bool, ...] = (False, True)
    trials: int = 200
    iterations: int = 300
    tol: float | None = None  # m; None: sqrt(algorithm.delta) of the scenario
    seed: int | None = None

    @property
    def n_cases(self) -> int:
        return len(self.noises) * len(self.algorithms) * len(self.cooperation)

    def tolerance(self, scenario: Scenario) -> float:
        """m: ``tol``, or sqrt(delta) of the scenario's stopping rule (a squared step below delta)."""
        return self.tol if self.tol is not None else float(np.sqrt(scenario.algorithm.delta))


@dataclass(frozen=True, eq=False)
class ConvergenceCase:
    """One algorithm under one noise model and cooperation mode, over all trials.

    residuals : (iterations,) eq. 5.103, averaged over trials and units.
    steps : (trials, iterations) m, per-trial step norms ||x^(n) - x^(n-1)|| (stacked units).
    errors : (trials, units) m, final position errors.
    """

    noise: str
    algorithm: str
    cooperative: bool
    n_units: int
    residuals: np.ndarray
    steps: np.ndarray
    report: ConvergenceReport
    errors: np.ndarray
    crlb_rmse_m: float
    wall_s: float
    interrupted: bool

    @property
    def final_residual(self) -> float:
        """The last value of eq. 5.103 (nan for a run that never iterated)."""
        return float(self.residuals[-1]) if self.residuals.size else float("nan")

    @property
    def trial_residuals(self) -> np.ndarray:
        """(trials,) each trial's own last residual, eq. 5.103 with M = 1."""
        return self.steps[:, -1] / self.n_units if self.steps.shape[1] else np.full(len(self.steps), np.nan)

    @property
    def trial_rms_errors(self) -> np.ndarray:
        """(trials,) m, RMS over units of each trial's final error."""
        return np.sqrt(np.mean(self.errors**2, axis=1))

    @property
    def rmse_m(self) -> float:
        return float(np.sqrt(np.mean(self.errors**2)))

    @property
    def median_iterations_to_tol(self) -> float | None:
        """Median over the converged trials (None if none converged)."""
        hit = self.report.iterations_to_tol[self.report.labels == Convergence.CONVERGED]
        return float(np.median(hit)) if hit.size else None


def noise_variant(scenario: Scenario, name: str) -> Scenario:
    """The scenario with [noise] model ``name``: the scenario's own table if it already uses that
    model, otherwise that model's defaults plus the keys of the scenario's table that it also
    has (e.g. sigma_w carries over from gaussian to exponential or outliers). Bad names or values raise
    ScenarioError with the source "<file> (with --noise <name>)"."""
    raw = copy.deepcopy(scenario.raw)
    current = raw.get("noise", {})
    if current.get("model", "gaussian") != name:
        fields = noise_model_fields(name) - {"model"}
        raw["noise"] = {"model": name, **{k: v for k, v in current.items() if k in fields}}
    try:
        return scenario_from_dict(raw, source=scenario.source)
    except ScenarioError as exc:
        raise ScenarioError(f"{scenario.source} (with --noise {name})", exc.field, exc.problem) from None


def _run_case(
    scenario: Scenario, noise: str, algorithm: str, cooperative: bool, spec: ConvergeSpec, tol: float,
    progress: Callable[[int, int], None] | None,
) -> ConvergenceCase:
    outcome = run_local(
        scenario, RunSpec(algorithm=algorithm, cooperative=cooperative, trials=spec.trials, seed=spec.seed,
                          record_history=True),
        progress=progress,
    )
    r = outcome.result
    steps = r.extras["step_norms"]
    report = classify_runs(steps, r.history, tol=tol, non_finite=r.status == Status.NON_FINITE)
    return ConvergenceCase(
        noise=noise, algorithm=algorithm, cooperative=cooperative, n_units=scenario.network().n_units,
        residuals=np.asarray(r.residuals, float), steps=steps, report=report, errors=outcome.errors,
        crlb_rmse_m=float(np.sqrt(np.mean(outcome.crlb_m**2))), wall_s=outcome.wall_s,
        interrupted=outcome.interrupted,
    )


def run_study(
    scenario: Scenario, spec: ConvergeSpec, *, progress: Callable[[int, int], None] | None = None
) -> Iterator[ConvergenceCase]:
    """Run the cases one after another, yielding each as it finishes (so partial output can be
    written). An interrupted case is yielded with ``interrupted`` set and ends the study.

    progress(done, total) counts iterations over all cases.
    """
    for name in spec.algorithms:
        if name not in ("csgp", "ccgp"):
            raise ValueError(f"convergence testing needs an iterative algorithm (csgp, ccgp), got {name!r}")
    base = scenario.with_overrides({"algorithm.max_iterations": spec.iterations, "algorithm.delta": DELTA_OFF})
    tol = spec.tolerance(scenario)
    variants = [(noise, noise_variant(base, noise)) for noise in spec.noises]  # validate all first
    total, done = spec.n_cases * spec.iterations, 0
    for noise, sc in variants:
        for algorithm in spec.algorithms:
            for cooperative in spec.cooperation:
                offset = done
                tick = (lambda n, _total, o=offset: progress(o + n, total)) if progress else None
                case = _run_case(sc, noise, algorithm, cooperative, spec, tol, tick)
                done += spec.iterations
                yield case
                if case.interrupted:
                    return
