"""The claim checks of thesis Sec. 5.5 on constructed inputs (each must be able to fail) and the Fig. 5.3 CRLB."""

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coordinator.studies.reproduce.papers import keskin2018
from coordinator.studies.reproduce.papers import keskin2018_claims as checks
from coordinator.scenario.model import load_scenario
from coordinator.scenario.shipped import SCENARIOS_DIR

POWERS = (0.01, 0.1, 1.0, 10.0)


def _rows(rmse):
    """Sweep-like rows from rmse(algorithm, coop, power) with CRLB = 0.1 / power."""
    return [{"anchors.*.power_w": json.dumps(p), "algorithm": a, "cooperative": str(c).lower(),
             "rmse_m": repr(float(rmse(a, c, p))), "crlb_coop_m": repr(0.08 / p), "crlb_noncoop_m": repr(0.1 / p)}
            for p in POWERS for a in ("csgp", "ccgp", "mle") for c in (False, True)]


def _curves(ccgp_plateau):
    n = np.arange(1, 301)
    out = {}
    for p in (0.1, 1.0):
        out[(p, "csgp", False)] = 3.0 * 0.8**n
        out[(p, "csgp", True)] = 3.0 * 0.9**n
        for c in (False, True):
            out[(p, "ccgp", c)] = np.full(300, ccgp_plateau[p]) * (1 + 0.3 * (-1.0) ** n)
    return out


def test_fig56_check_accepts_a_limit_cycle_that_shrinks_with_snr():
    assert checks._claim_fig56(_curves({0.1: 5e-2, 1.0: 8e-3}), "p").holds


def test_fig56_check_rejects_a_limit_cycle_that_grows_with_snr():
    assert not checks._claim_fig56(_curves({0.1: 8e-3, 1.0: 5e-2}), "p").holds


def test_beat_mle_check_follows_the_rows():
    mle_worse = _rows(lambda a, c, p: (2.0 if a == "mle" else 1.0) / p)
    mle_better = _rows(lambda a, c, p: (0.5 if a == "mle" else 1.0) / p)
    assert checks._claim_beat_mle(mle_worse, "p").holds
    claim = checks._claim_beat_mle(mle_better, "p")
    assert not claim.holds and "fails for" in claim.reason


def test_crlb_rate_check_needs_a_constant_ratio():
    parallel = _rows(lambda a, c, p: 2.5 * (0.08 if c else 0.1) / p)
    flattening = _rows(lambda a, c, p: 0.3 / np.sqrt(p))
    assert checks._claim_crlb_rate(parallel, "p").holds
    assert not checks._claim_crlb_rate(flattening, "p").holds


@pytest.fixture(scope="module")
def thesis_bounds():
    scenario = load_scenario(SCENARIOS_DIR / "keskin2018.toml")
    return keskin2018._bounds_3d(scenario, keskin2018.POWER_KEY, np.array([0.01, 0.3, 10.0]))


def test_fig53_bounds_reproduce_the_prototype_values(thesis_bounds):
    """Fig. 5.3, reference prototype: 3-D CRLB at 300 mW, nc 1.466/0.837 m and c 1.036/0.702 m (43.0/13.5 cm)."""
    assert_allclose(thesis_bounds["noncoop"][1], [1.466, 0.837], rtol=2e-3)
    assert_allclose(thesis_bounds["coop"][1], [1.036, 0.702], rtol=2e-3)
    claim = checks._claim_fig53(thesis_bounds, "p")
    assert claim.holds and "43.0 / 13.5 cm" in claim.vlpnet_value
