"""The neighbour table: iterates by iteration (with prev), staleness and drop."""

import numpy as np

from agents.net.neighbours import NeighbourTable


def test_neighbour_store_keeps_prev_and_rejects_repeats():
    t = NeighbourTable([("V2", 1, 1)], staleness_s=1.0)
    nb = t.by_id["V2"]
    assert nb.store(5, np.ones(3), np.zeros(3))
    assert set(nb.estimates) == {4, 5} and nb.latest_iter == 5
    assert not nb.store(5, np.ones(3), np.zeros(3))  # a duplicate brings nothing
    assert nb.store(3, np.full(3, 3.0), None)  # late, but fills a hole
    nb.store(20, np.ones(3), None)
    assert min(nb.estimates) >= 16  # old iterations are pruned


def test_neighbour_dropped_after_staleness_only():
    t = NeighbourTable([("V2", 1, 1), ("V3", 2, 2)], staleness_s=2.0)
    t.by_id["V2"].store(0, np.zeros(3), None)
    assert t.dropped(0.0) == {2}  # never heard: no position to use
    t.set_alive("V2", False, now_s=10.0)
    assert 1 not in t.dropped(11.9) and 1 in t.dropped(12.1)
    t.set_alive("V2", True, now_s=13.0)
    assert 1 not in t.dropped(20.0)
