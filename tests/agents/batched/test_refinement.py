import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.algorithms.refine import RefineOptions, refine_step
from agents.batched.refinement import initial_covariances, run_refinement
from agents.sets import with_heights
from agents.unit_links import build_unit_links
from channel.measurements import draw_measurements

SIGMA_W = 1.336e-8
ROOM = np.array([10.0, 10.0])


def _setup(scenario, trials=12, seed=5):
    network = scenario.network()
    meas = draw_measurements(network, scenario.truth, scenario.noise_model(), seed=seed, trials=trials)
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=scenario.heights)
    mu = scenario.truth[None, :, :2] + np.random.default_rng(seed).normal(0, 0.3, (trials, 2, 2))
    return links, mu


@pytest.mark.parametrize("uncertainty", [False, True])
def test_per_unit_step_matches_the_batched_driver_sequential(at_power, uncertainty):
    links, mu = _setup(at_power(0.3))
    opts = RefineOptions(max_rounds=3, delta=0.0, neighbour_uncertainty=uncertainty)
    batched = run_refinement(links, mu, ROOM, opts)
    z, cov = mu.copy(), initial_covariances(links, mu, opts)
    for n in range(3):  # what the agents do: unit j steps with its neighbours' latest broadcasts
        for j in range(2):
            for t in range(mu.shape[0]):  # one agent, one trial at a time
                one = links.take_trials(np.array([t]))
                r = refine_step(one, np.array([j]), z[[t]][:, [j]], mu[[t]][:, [j]],
                                with_heights(z[[t]], links.heights), cov[[t]] if uncertainty else None,
                                room=ROOM, opts=opts, explore=n == 0)
                z[t, j], cov[t, j] = r.x[0, 0], r.cov[0, 0]
    assert_allclose(batched.x, z, rtol=0, atol=1e-12)
    assert_allclose(batched.extras["cov"], cov, rtol=1e-9, atol=0)


def test_per_unit_step_matches_the_batched_driver_synchronous(at_power):
    links, mu = _setup(at_power(1.0))
    opts = RefineOptions(max_rounds=2, delta=0.0, schedule="synchronous")
    batched = run_refinement(links, mu, ROOM, opts)
    z = mu.copy()
    for n in range(2):
        before = with_heights(z, links.heights)  # every unit reads the previous round's broadcasts
        z = np.concatenate([refine_step(links, np.array([j]), z[:, [j]], mu[:, [j]], before, None,
                                        room=ROOM, opts=opts, explore=n == 0).x for j in range(2)], axis=1)
    assert_allclose(batched.x, z, rtol=0, atol=1e-12)


def test_finished_trials_leave_the_batch_unchanged(at_power):
    links, mu = _setup(at_power(1.0), trials=8)
    opts = RefineOptions(max_rounds=40)
    batched = run_refinement(links, mu, ROOM, opts)
    for t in (0, 5):
        alone = run_refinement(links.take_trials(np.array([t])), mu[[t]], ROOM, opts)
        assert_allclose(alone.x[0], batched.x[t], rtol=0, atol=1e-12)
        assert alone.iterations[0] == batched.iterations[t]


def test_run_refinement_rejects_an_unknown_schedule(at_power):
    links, mu = _setup(at_power(1.0), trials=2)
    with pytest.raises(ValueError, match="schedule"):
        run_refinement(links, mu, ROOM, RefineOptions(schedule="random"))
