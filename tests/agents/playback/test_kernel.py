"""The compiled per-vehicle updates (agents/playback/kernel.py) make what the numpy step functions
make: ``unit_update`` is ``csgp_step`` and ``refine_round`` is ``refine_step`` for one row."""

import numpy as np
import pytest

from agents.algorithms.csgp import csgp_step
from agents.algorithms.refine import refine_step
from agents.batched.kernel import fused_args, unit_update
from agents.playback.kernel import refine_constants, refine_round, row_tables
from agents.playback.tracker import UNBOUNDED, TrackerOptions, epoch_problem

CENTRE = np.array([[40.0, -1.75], [52.0, -1.75], [47.0, 1.75], [60.0, 1.75]])


@pytest.fixture
def noisy_problem(road_fleet, road_epoch):
    """A cooperative epoch of four cars with noisy RSS, and starts up to 0.6 m off."""
    fleet = road_fleet(4)
    rng = np.random.default_rng(5)
    e = road_epoch(fleet, 1, CENTRE, np.ones(4, bool), rss=lambda net, truth: None)
    from channel.links import link_gains

    truth = fleet.positions(CENTRE)
    rss = link_gains(e.network, truth) + 1.336e-8 * rng.standard_normal(e.network.n_links)
    problem = epoch_problem(e.network, rss, e.sigma_w, np.ones(4, bool), TrackerOptions())
    return problem, rng


def test_refine_round_is_refine_step_for_one_row(noisy_problem):
    problem, rng = noisy_problem
    options, constants = TrackerOptions(), refine_constants(TrackerOptions().refine)
    tables = row_tables(problem.links)
    accepted = rejected = 0
    for spread in np.linspace(0.05, 3.0, 30):  # far starts: the guard keeps mu (cost, view, linearity)
        mu = CENTRE + rng.normal(0, 0.02, CENTRE.shape)
        z = CENTRE + rng.normal(0, spread, CENTRE.shape)
        positions = problem.sets.full_positions(z[None])
        rows = np.flatnonzero(problem.has_links)
        ref = refine_step(problem.links, rows, z[None, rows], mu[None, rows], positions, None, room=UNBOUNDED,
                          opts=options.refine)
        for r, j in enumerate(rows):
            x = refine_round(tables, j, z[j], mu[j], np.ascontiguousarray(positions[0]), constants)
            assert np.max(np.abs(x - ref.x[0, r])) <= 1e-9
            accepted += bool(ref.accepted[0, r])
            rejected += not ref.accepted[0, r]
    assert accepted and rejected  # both branches of the guard were compared


def test_unit_update_is_csgp_step_for_one_row(noisy_problem):
    problem, rng = noisy_problem
    sets = problem.sets
    args = fused_args(sets, np.zeros((1, 4, 2)), np.zeros((1, 4, 1)), np.arange(1), np.zeros(1, np.int64),
                      np.zeros(1, np.int64), algorithm="csgp", schedule="synchronous", beta=1e-3, xi=0.5)
    for _ in range(10):
        z = CENTRE + rng.normal(0, 0.5, CENTRE.shape)
        positions = sets.full_positions(z[None])
        ref = csgp_step(sets, np.arange(4), z[None], positions, np.ones((1, 4)), beta=1e-3, xi=0.5)
        for j in range(4):
            x, lam, _ = unit_update(args, np.ascontiguousarray(positions[0]), j, z[j], np.ones(1))
            assert np.max(np.abs(x - ref.x[0, j])) <= 1e-9 and lam[0] == pytest.approx(ref.lam[0, j])
