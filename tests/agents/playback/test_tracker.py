"""The per-epoch tracker of the playback (agents/playback/tracker.py): budgets, link rules, refinement."""

import numpy as np
import pytest

from agents.playback.tracker import EpochSolver, TrackerOptions, epoch_problem, heard_back

CENTRE = np.array([[40.0, -1.75], [52.0, -1.75], [47.0, 1.75]])  # two cars in a lane, one beside them


def _solve(problem, start, first, options):
    rows = np.flatnonzero(problem.has_links)
    solver = EpochSolver(problem, rows, start, first[rows], options)
    for n in range(solver.iterations):
        solver.step(n)
    return solver


def test_budget_adds_the_refinement_rounds_only_for_csgp_ml():
    first = np.array([True, False])
    assert TrackerOptions(iterations=10, first_iterations=200, refine_rounds=3).budget(first).tolist() == [203, 13]
    assert TrackerOptions(algorithm="csgp", iterations=10, first_iterations=200).budget(first).tolist() == [200, 10]


def test_heard_back_marks_the_v2v_links_whose_sender_hears_its_receiver(road_fleet, road_epoch):
    net = road_epoch(road_fleet(3), 0, CENTRE, np.ones(3, bool)).network
    marked = heard_back(net)
    rx, tx, coop = net.link_rx_unit, net.link_tx_unit, net.link_is_coop
    pairs = set(zip(rx[coop].tolist(), tx[coop].tolist()))
    expected = [bool(c) and (int(t), int(r)) in pairs for r, t, c in zip(rx, tx, coop)]
    assert marked.tolist() == expected
    assert marked.any() and not marked[~coop].any()


def test_a_vehicle_at_its_first_fix_is_left_out_of_its_neighbours_problems(road_fleet, road_epoch):
    ep = road_epoch(road_fleet(3), 0, CENTRE, np.ones(3, bool))
    net = ep.network
    settled = np.array([True, False, True])  # vehicle 1 has just started under a street light
    problem = epoch_problem(net, ep.measurements, ep.sigma_w, settled, TrackerOptions())
    used_in_sets = problem.sets.link[problem.sets.valid]
    links = problem.links
    incoming = links.sign > 0
    from_1 = net.link_is_coop & (net.link_tx_unit == 1)
    into_1 = net.link_is_coop & (net.link_rx_unit == 1)
    assert from_1.any() and into_1.any()
    # nobody uses vehicle 1's LEDs: not in CSGP, not as an incoming link of the refinement
    assert not np.isin(np.flatnonzero(from_1), _global(net, settled, used_in_sets)).any()
    assert not (links.valid & incoming & (links.other_unit == 1)).any()
    # vehicle 1 uses its settled neighbours' LEDs, and nobody refines with links into vehicle 1's PDs
    assert (links.valid[1] & incoming[1] & (links.other_unit[1] >= 0)).any()
    assert not (links.valid & ~incoming & (links.other_unit == 1)).any()


def _global(net, settled, sub_links):
    """Map link indices of the CSGP subnetwork back to ``net``'s (the incoming links kept, in order)."""
    coop, tx = net.link_is_coop, np.maximum(net.link_tx_unit, 0)
    return np.flatnonzero(~coop | settled[tx])[sub_links]


@pytest.mark.parametrize("cooperative", [True, False])
def test_refinement_rounds_go_on_where_bounded_csgp_stops(road_fleet, road_epoch, cooperative):
    """Noiseless, from 0.5 m off: 10 CSGP steps stop 0.1-0.2 m short; each damped Gauss-Newton
    round after them removes most of what is left (all of it without the V2V coupling)."""
    ep = road_epoch(road_fleet(3), 0, CENTRE, np.ones(3, bool))
    start = CENTRE + np.array([[0.5, 0.3], [-0.4, 0.2], [0.3, -0.5]])
    err = {}
    for algorithm, rounds in (("csgp", 1), ("csgp-ml", 3), ("csgp-ml", 10)):
        options = TrackerOptions(cooperative=cooperative, algorithm=algorithm, iterations=10, refine_rounds=rounds)
        problem = epoch_problem(ep.network, ep.measurements, ep.sigma_w, np.ones(3, bool), options)
        z = _solve(problem, start, np.zeros(3, bool), options).z[0]
        err[algorithm, rounds] = np.linalg.norm(z - CENTRE, axis=-1).max()
    assert err["csgp", 1] > 0.1
    assert err["csgp-ml", 3] < err["csgp", 1] / 5
    assert err["csgp-ml", 10] < err["csgp-ml", 3] / 2
    if not cooperative:
        assert err["csgp-ml", 10] < 1e-5


def test_a_row_whose_budget_is_spent_stays_at_its_last_iterate(road_fleet, road_epoch):
    ep = road_epoch(road_fleet(3), 0, CENTRE, np.ones(3, bool))
    options = TrackerOptions(iterations=2, first_iterations=30, refine_rounds=1)
    problem = epoch_problem(ep.network, ep.measurements, ep.sigma_w, np.array([True, False, True]), options)
    solver = EpochSolver(problem, np.arange(3), CENTRE + 0.3, np.array([False, True, False]), options)
    assert solver.iterations == 31
    for n in range(3):
        solver.step(n)
    settled_after_budget = solver.z[0, [0, 2]].copy()
    for n in range(3, solver.iterations):
        solver.step(n)
    np.testing.assert_array_equal(solver.z[0, [0, 2]], settled_after_budget)
    assert np.linalg.norm(solver.z[0, 1] - CENTRE[1]) < 0.05  # the new vehicle went on to its first fix
