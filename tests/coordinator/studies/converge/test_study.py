"""Convergence classes of the real algorithms on the thesis network (Keskin 2018, Figs. 5.6 and 5.8).

CCGP with Gaussian noise limit-cycles (the residual plateaus), CSGP-nc converges, and with
subtractive exponential noise (the consistent case) CCGP has no plateau.
"""

import numpy as np
import pytest

from agents.convergence import Convergence
from coordinator.studies.converge.study import ConvergeSpec, noise_variant, run_study
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import load_scenario


@pytest.fixture
def keskin(repo_root):
    return load_scenario(repo_root / "scenarios" / "keskin2018.toml")


def _cases(scenario, power_w: float, trials: int, *studies: dict) -> dict[tuple[str, str, bool], object]:
    """Cases of one or more studies at ceiling power power_w, keyed by (noise, algorithm, coop)."""
    sc = scenario.with_overrides({"anchors.*.power_w": power_w})
    return {(c.noise, c.algorithm, c.cooperative): c
            for kw in studies or ({},) for c in run_study(sc, ConvergeSpec(trials=trials, iterations=300, **kw))}


def _share(case, cls: Convergence) -> float:
    return float(np.mean(case.report.labels == cls))


def _check_fig_5_6_and_5_8(cases) -> None:
    for coop in (False, True):
        assert _share(cases["gaussian", "ccgp", coop], Convergence.LIMIT_CYCLE) > 0.5
        exp = cases["exponential", "ccgp", coop]
        assert _share(exp, Convergence.LIMIT_CYCLE) <= 0.05
        assert _share(exp, Convergence.CONVERGED) + _share(exp, Convergence.STALLED) >= 0.95
    assert _share(cases["gaussian", "csgp", False], Convergence.CONVERGED) > 0.8
    assert _share(cases["gaussian", "csgp", False], Convergence.LIMIT_CYCLE) == 0.0


def test_classes_at_100_mw_quick(keskin):
    cases = _cases(keskin, 0.1, 40, dict(noises=("gaussian", "exponential"), algorithms=("ccgp",)),
                   dict(noises=("gaussian",), algorithms=("csgp",), cooperation=(False,)))
    _check_fig_5_6_and_5_8(cases)
    case = cases["gaussian", "ccgp", True]
    assert case.residuals.shape == (300,) and case.steps.shape == (40, 300)
    assert sum(case.report.counts().values()) == 40


PLATEAUS = {(0.1, False): 4.4e-2, (0.1, True): 9.5e-2, (1.0, False): 8.2e-3, (1.0, True): 1.4e-2}


@pytest.mark.slow
@pytest.mark.parametrize("power_w", [0.1, 1.0])
def test_classes_and_plateaus_200_trials(keskin, power_w):
    """Also the reference prototype's residual levels (M = 200): CCGP's Gaussian plateau (4.4e-2 nc / 9.5e-2 c at
    100 mW, 8.2e-3 / 1.4e-2 at 1 W, within a factor 2), and its decay below 1e-3 with exponential noise."""
    cases = _cases(keskin, power_w, 200)
    _check_fig_5_6_and_5_8(cases)
    for coop in (False, True):
        plateau = cases["gaussian", "ccgp", coop].residuals[200:].mean()
        expected = PLATEAUS[power_w, coop]
        assert expected / 2 < plateau < expected * 2, plateau
        assert cases["exponential", "ccgp", coop].residuals[-50:].mean() < 1e-3


def test_noise_variant_carries_sigma_and_rejects_unknown_names(keskin):
    s = keskin.with_overrides({"noise.sigma_w": 2e-8})
    out = noise_variant(s, "outliers")
    assert out.noise_model().name == "outliers" and out.noise_model().sigma_w(np.zeros(1))[0] == 2e-8
    assert noise_variant(s, "shot-thermal").noise_model().name == "shot-thermal"
    assert noise_variant(s, "gaussian").raw["noise"] == s.raw["noise"]
    with pytest.raises(ScenarioError) as info:
        noise_variant(s, "pink")
    assert info.value.source == f"{keskin.source} (with --noise pink)"
    assert info.value.field == "noise" and "unknown noise model 'pink'" in info.value.problem


def test_run_study_rejects_one_shot_estimators(keskin):
    with pytest.raises(ValueError, match="iterative algorithm"):
        next(run_study(keskin, ConvergeSpec(algorithms=("mle",), trials=1, iterations=2)))
