"""PASS (Zhou 2018): invariants (Sec. III, Alg. 1), ranking at an equal budget (Figs. 4-7), SNR (Fig. 8)."""

import numpy as np
import pytest

from anchors.estimators.pointing.annealing import SimulatedAnnealing
from anchors.estimators.pointing.pass_search import Pass, acceptance_probability, detection_directions
from anchors.estimators.pointing.pso import ParticleSwarm
from coordinator.studies.reproduce.papers.zhou2018 import pointing_model, run_estimator


def test_detection_points_lie_on_a_circle_normal_to_u(rng):
    u = rng.normal(size=(6, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    d = detection_directions(u, rng.uniform(0, 2 * np.pi, (6, 9)))
    np.testing.assert_allclose(np.einsum("nki,ni->nk", d, u), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)


def test_acceptance_probability_is_a_probability_that_falls_with_k_and_loss():
    ll, best = 0.0, 0.0
    p = acceptance_probability(np.arange(1, 6)[:, None], np.array([-0.1, -1.0, -5.0]), ll, best, 2.0, 0.1)
    assert np.all((p > 0) & (p <= 1))
    assert np.all(np.diff(p, axis=0) < 0) and np.all(np.diff(p, axis=1) < 0)
    assert acceptance_probability(3, 0.5, 0.0, 0.5, 2.0, 0.1) == 1.0  # a better move is always taken


def test_searches_spend_the_same_likelihood_budget(zhou_setup):
    p = zhou_setup.problem
    y = np.zeros((1, *p.observed.shape))
    budgets = [est.estimate(y, p, rng=np.random.default_rng(0)).extras["evaluations"][0]
               for est in (Pass(), ParticleSwarm(), SimulatedAnnealing())]
    assert budgets == [20 + 50 * 200, 200 * 51, 200 * 51]


def _ranking(trials, seed):
    """Mean position error of each search over the same random poses (Zhou 2018 Sec. VI-A setup, 20 dB)."""
    res, _, _ = run_estimator({"PASS": Pass(), "PSO": ParticleSwarm(), "SA": SimulatedAnnealing()}, pointing_model(),
                     np.random.default_rng(seed), 20.0, trials)
    return {k: v["pos"].mean() for k, v in res.items()}


def test_pass_beats_pso_and_sa_at_an_equal_budget_quick():
    err = _ranking(40, seed=11)
    assert err["PASS"] < err["PSO"] and err["PASS"] < err["SA"]


@pytest.mark.slow
@pytest.mark.timeout(3600)  # minutes on a loaded 2-core machine
def test_pass_beats_pso_and_sa_at_an_equal_budget_over_200_poses():
    err = _ranking(200, seed=8)
    assert err["PASS"] < err["PSO"] and err["PASS"] < err["SA"]


@pytest.mark.slow
@pytest.mark.timeout(3600)  # minutes on a loaded 2-core machine
def test_pass_error_falls_with_snr():
    model = pointing_model()
    medians = [np.median(run_estimator({"PASS": Pass()}, model, np.random.default_rng(9), snr, 60)[0]["PASS"]["pos"])
               for snr in (0.0, 20.0, 40.0)]
    assert medians[0] > medians[1] > medians[2]
