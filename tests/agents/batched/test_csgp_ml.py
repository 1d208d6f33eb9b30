"""csgp-ml against CSGP and the CRLB on the thesis network (fixed seeds, same measurements)."""

import numpy as np
import pytest

from coordinator.run.runner import RunSpec, bounds, run_local

POWERS_W = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)


def _rmse(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(errors**2)))


def _point(scenario, cooperative, trials, seed):
    """(csgp-ml RMSE, CSGP RMSE on the same measurements, 2-D CRLB RMS over units)."""
    out = run_local(scenario, RunSpec(algorithm="csgp-ml", cooperative=cooperative, trials=trials, seed=seed,
                                      record_history=False))
    csgp_errors = np.linalg.norm(out.result.extras["csgp_x"] - scenario.truth[:, :2], axis=-1)
    crlb = bounds(scenario)[0 if cooperative else 1]
    return _rmse(out.errors), _rmse(csgp_errors), float(np.sqrt(np.mean(crlb**2)))


@pytest.mark.parametrize("cooperative", [True, False])
@pytest.mark.parametrize("power_w", [0.1, 1.0])
def test_csgp_ml_quick_not_worse_than_csgp_and_near_crlb(at_power, power_w, cooperative):
    ml, csgp, crlb = _point(at_power(power_w), cooperative, trials=60, seed=11)
    assert ml <= 1.02 * csgp  # stated margin: 2% over CSGP on the same 60 trials
    if power_w >= 1.0:
        assert ml <= 1.15 * crlb  # 60 trials: the RMSE itself scatters by about 7%


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("cooperative", [True, False])
def test_csgp_ml_goal_over_the_thesis_sweep(at_power, cooperative, seed):
    """The goal of docs/csgp-ml.md against CSGP and the CRLB, 200 trials per point (MLE side: there)."""
    for power_w in POWERS_W:
        ml, csgp, crlb = _point(at_power(power_w), cooperative, trials=200, seed=seed)
        assert ml <= 1.05 * csgp, (power_w, ml, csgp)
        if power_w >= 1.0:
            assert ml <= 1.1 * crlb, (power_w, ml, crlb)
