import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.algorithms.refine import RefineOptions, gauss_newton_step, local_covariance, nonlinearity, refine_step
from agents.batched.csgp_ml import refine_csgp
from agents.batched.engine import EngineOptions, run_engine
from agents.sets import build_sets, with_heights
from agents.unit_links import build_unit_links, link_values
from anchors.initialisation import closest_connected_led
from channel.links import link_gains
from channel.measurements import draw_measurements

SIGMA_W = 1.336e-8


def _noisy_links(scenario, trials, seed=3, cooperative=True):
    network = scenario.network()
    meas = draw_measurements(network, scenario.truth, scenario.noise_model(), seed=seed, trials=trials)
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=scenario.heights,
                             cooperative=cooperative)
    return meas, links


@pytest.mark.parametrize("cooperative", [True, False])
def test_csgp_ml_noiseless_returns_truth(thesis, cooperative):
    network, truth = thesis.network(), thesis.truth
    meas = link_gains(network, truth)[None]
    sets = build_sets(network, meas, heights=thesis.heights, cooperative=cooperative)
    z0 = closest_connected_led(network, truth, dim=2, room=thesis.room)[None]
    first = run_engine(sets, z0, EngineOptions(max_iterations=100))  # CSGP stopped early: still off the truth
    assert np.max(np.linalg.norm(first.x - truth[:, :2], axis=-1)) > 1e-4
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=thesis.heights,
                             cooperative=cooperative)
    out = refine_csgp(first, links, thesis.room, RefineOptions(max_rounds=2000, delta=1e-24))
    assert_allclose(out.x[0], truth[:, :2], atol=1e-6)
    assert np.all(out.extras["accepted"])


def test_gauss_newton_never_increases_the_cost(at_power):
    scenario = at_power(0.1)
    _, links = _noisy_links(scenario, trials=40)
    rng = np.random.default_rng(7)
    mu = scenario.truth[None, :, :2] + rng.normal(0, 1.0, (40, 2, 2))
    z = np.clip(mu + rng.normal(0, 0.5, mu.shape), 0.0, 10.0)
    positions = with_heights(z, scenario.heights)
    opts = RefineOptions(inner_iterations=3)
    rows = np.array([0])
    before = link_values(links, rows, z[:, rows], positions).cost()
    new = gauss_newton_step(links, rows, z[:, rows], positions, None, np.array([10.0, 10.0]), opts)
    after = link_values(links, rows, new, positions).cost()
    assert np.all(after <= before) and np.any(after < before)
    assert np.all((new >= 0) & (new <= 10))


def test_nonlinearity_grows_quadratically_with_the_region(thesis):
    _, links = _noisy_links(thesis, trials=5)
    z = thesis.truth[None, :, :2].repeat(5, 0)
    positions = with_heights(z, thesis.heights)
    rows = np.arange(2)
    v = link_values(links, rows, z, positions)
    cov = local_covariance(v)
    wide = nonlinearity(links, rows, z, positions, None, v, cov, 2.0)
    narrow = nonlinearity(links, rows, z, positions, None, v, cov, 1.0)
    assert_allclose(narrow, wide / 4.0, rtol=0.15)  # second-order remainder of the linearisation


def test_refine_step_keeps_the_anchor_where_the_guard_refuses(at_power):
    scenario = at_power(0.01)  # 10 mW: the likelihood is far from linear over the unit's spread
    _, links = _noisy_links(scenario, trials=30, cooperative=False)
    mu = scenario.truth[None, :, :2] + np.random.default_rng(1).normal(0, 1.0, (30, 2, 2))
    step = refine_step(links, np.arange(2), mu, mu, with_heights(mu, scenario.heights), None,
                       room=np.array([10.0, 10.0]))
    refused = ~step.accepted
    assert refused.mean() > 0.5
    assert_allclose(step.x[refused], mu[refused], atol=0)


def test_a_unit_with_no_link_in_view_takes_no_step(thesis):
    """Above the ceiling (3-D) every LED is behind the PDs: F_j = 0, so no step (not a singular solve)."""
    network = thesis.network()
    meas = link_gains(network, thesis.truth)[None]
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=None, cooperative=False)
    above = np.array([[[2.0, 3.0, 10.0], [7.0, 8.0, 12.0]]])
    assert np.all(link_values(links, np.arange(2), above, above).information() == 0)
    out = gauss_newton_step(links, np.arange(2), above, above, None, np.full(3, 20.0), RefineOptions())
    assert_allclose(out, above, atol=0)
