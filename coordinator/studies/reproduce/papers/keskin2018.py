"""Keskin 2018, Chapter 5 (cooperative VLP, Sec. 5.5): Figs. 5.3-5.8 and the claims of its Sec. 5.5.

- Figs. 5.3/5.4: per-unit 3-D CRLB sqrt tr [J^-1]_jj (eqs. 5.11-5.12), cooperative and not, against
  the ceiling power P_c (P_v = 1 W) and the unit-LED power P_v (P_c = 1 W).
- Figs. 5.5/5.7: RMSE of CSGP, CCGP and the multistart MLE (eq. 5.9), cooperative and not, against
  P_c under Gaussian and subtractive exponential noise, with the 2-D CRLB (RMS over units); these
  are `vlpnet sweep` runs, so the full run is resumable and uses worker processes.
- Figs. 5.6/5.8: residual curves of eq. 5.103 at P_c = 100 mW and 1 W, 300 iterations.

Settings [vlpnet's choice]: the full run uses 200 trials per point and the MLE with 100 starts under
Gaussian noise (thesis Sec. 5.5) and 25 under exponential noise, as vlpnet's reference prototype (an
independent numpy run) did, so that its table compares like with like; a start costs the same under
both noises, and the exponential MLE is the weaker baseline anyway (it assumes Gaussian noise).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coordinator.studies.reproduce.claims import Claim
from coordinator.studies.reproduce.papers import keskin2018_claims as checks
from coordinator.studies.reproduce.papers import keskin2018_figures as figures
from coordinator.scenario.model import Scenario, load_scenario
from coordinator.studies.sweep.engine import SweepPlan, point_seed, run_sweep
from coordinator.scenario.shipped import SCENARIOS_DIR

__all__ = ["claims", "PAPER", "Settings", "QUICK", "FULL"]

PAPER = "keskin2018-ch5"
POWER_KEY = "anchors.*.power_w"
UNIT_LED_KEY = "units.*.leds.*.power_w"
_SCENARIO = SCENARIOS_DIR / "keskin2018.toml"
RESIDUAL_POWERS = (0.1, 1.0)  # W, Figs. 5.6 and 5.8
RESIDUAL_ITERATIONS = 300


@dataclass(frozen=True)
class Settings:
    """How much Monte Carlo a run spends (the quick run trades accuracy for time)."""

    powers_w: tuple[float, ...]
    trials: int
    mle_starts_gaussian: int
    mle_starts_exponential: int
    residual_trials: int

    def describe(self) -> str:
        return (f"{self.trials} trials per point at P_c = {', '.join(f'{p:g}' for p in self.powers_w)} W; "
                f"MLE with {self.mle_starts_gaussian} starts (Gaussian) and {self.mle_starts_exponential} "
                f"(exponential); residual curves over {self.residual_trials} trials, "
                f"{RESIDUAL_ITERATIONS} iterations; every other setting (seed, algorithm parameters, sigma) "
                f"from scenarios/{_SCENARIO.name}")


FULL = Settings(powers_w=(0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0), trials=200, mle_starts_gaussian=100,
                mle_starts_exponential=25, residual_trials=200)
QUICK = Settings(powers_w=(0.01, 0.1, 1.0, 10.0), trials=12, mle_starts_gaussian=6, mle_starts_exponential=4,
                 residual_trials=20)
# W, Figs. 5.3/5.4: a fine log grid plus the thesis' decades (cheap: no Monte Carlo)
_CRLB_POWERS = np.union1d(np.geomspace(0.01, 10.0, 31), FULL.powers_w)


def _bounds_3d(scenario: Scenario, key: str, powers: np.ndarray) -> dict[str, np.ndarray]:
    """Per-unit 3-D CRLBs (powers, units) m, cooperative and not, with ``key`` set to each power."""
    from coordinator.run.runner import bounds

    pairs = [bounds(scenario.with_overrides({key: float(p)}), dim=3) for p in powers]
    return {"powers_w": np.asarray(powers, float), "coop": np.array([c for c, _ in pairs]),
            "noncoop": np.array([n for _, n in pairs])}


def _residual_curves(scenario: Scenario, noise: str, trials: int, seed: int) -> dict[tuple[float, str, bool], np.ndarray]:
    """Eq. 5.103 residuals over a fixed 300 iterations, by (power, algorithm, cooperative)."""
    from coordinator.run.runner import RunSpec, run_local

    curves = {}
    fixed = {"noise.model": noise, "algorithm.max_iterations": RESIDUAL_ITERATIONS, "algorithm.delta": 1e-300}
    for power in RESIDUAL_POWERS:
        sc = scenario.with_overrides({**fixed, POWER_KEY: power})
        for algorithm in ("csgp", "ccgp"):
            for coop in (False, True):
                out = run_local(sc, RunSpec(algorithm=algorithm, cooperative=coop, trials=trials,
                                            seed=point_seed(seed, {POWER_KEY: power}), record_history=False))
                if out.interrupted:
                    raise KeyboardInterrupt
                rho = np.zeros(RESIDUAL_ITERATIONS)
                rho[: len(out.result.residuals)] = out.result.residuals  # finished trials add 0 (eq. 5.103)
                curves[(power, algorithm, coop)] = rho
    return curves


def _plans(base: Scenario, settings: Settings) -> list[tuple[str, str, SweepPlan]]:
    """(noise, group, plan): the cheap projection algorithms first, the MLE last, each resumable."""
    starts = {"gaussian": settings.mle_starts_gaussian, "exponential": settings.mle_starts_exponential}
    groups = (("projection", ("csgp", "ccgp")), ("mle", ("mle",)))
    return [(noise, group, SweepPlan(scenario=base.with_overrides({"algorithm.mle_starts": starts[noise]}),
                                     axes={POWER_KEY: list(settings.powers_w)}, algorithms=algorithms,
                                     noises=(noise,), trials=settings.trials, seed=base.seed))
            for group, algorithms in groups for noise in starts]


def claims(*, quick: bool, out_dir: Path, progress: Callable[[int, int], None] | None,
           workers: int = 1) -> list[Claim]:
    """Regenerate Figs. 5.3-5.8 under ``out_dir/figures`` and check every claim of thesis Sec. 5.5."""
    settings = QUICK if quick else FULL
    base = load_scenario(_SCENARIO)
    fig_dir, run_dir = out_dir / "figures", out_dir / "runs" / PAPER
    fig_dir.mkdir(parents=True, exist_ok=True)
    plans = _plans(base, settings)
    total = sum(len(p.tasks()) for _, _, p in plans) + 2 + 2 * 2 * 2 * len(RESIDUAL_POWERS)
    done = 0

    def tick(step: int = 1) -> None:
        nonlocal done
        done += step
        if progress is not None:
            progress(done, total)

    def sweep(noise: str, group: str, plan: SweepPlan) -> list[dict[str, str]]:
        nonlocal done
        offset, n = done, len(plan.tasks())
        sub = (lambda d, t: progress(offset + n - t + d, total)) if progress else None
        rows = run_sweep(plan, run_dir / ("quick" if quick else "full") / f"{noise}-{group}",
                         workers=workers, progress=sub).rows
        done = offset + n
        return rows

    crlb_pc = _bounds_3d(base, POWER_KEY, _CRLB_POWERS)
    tick()
    crlb_pv = _bounds_3d(base, UNIT_LED_KEY, _CRLB_POWERS)
    tick()
    rows: dict[str, list[dict[str, str]]] = {"gaussian": [], "exponential": []}
    residuals = {}
    for noise, group, plan in plans:
        if group == "mle" and not residuals:  # the curves are cheap: draw them before the slow MLE
            for name in rows:
                residuals[name] = _residual_curves(base, name, settings.residual_trials, base.seed)
                tick(2 * 2 * len(RESIDUAL_POWERS))
        rows[noise] += sweep(noise, group, plan)

    paths = figures.write_all(fig_dir, PAPER, crlb_pc=crlb_pc, crlb_pv=crlb_pv, rows=rows,
                              residuals=residuals, unit_ids=base.unit_ids)
    found = checks.build(crlb_pc=crlb_pc, crlb_pv=crlb_pv, rows=rows, residuals=residuals, paper=PAPER)
    checks.write_details(run_dir / "details.md", settings=settings.describe(), rows=rows, figures=paths,
                         out_dir=out_dir)
    return found
