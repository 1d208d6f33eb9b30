import numpy as np
from numpy.testing import assert_allclose

from agents.algorithms.grid_start import grid_start, room_grid
from agents.unit_links import build_unit_links
from channel.links import link_gains


def test_room_grid_covers_the_room_at_the_pitch():
    grid = room_grid(np.array([10.0, 5.0]), 0.3)
    assert grid.shape == (34 * 17, 2)
    assert np.all((grid > 0) & (grid < [10.0, 5.0]))
    assert_allclose(np.diff(np.unique(grid[:, 0])), 10.0 / 34, rtol=1e-12)


def test_grid_start_leaves_a_wrong_basin_and_keeps_a_good_point(thesis):
    network = thesis.network()
    meas = link_gains(network, thesis.truth)[None].repeat(2, 0)  # noiseless
    links = build_unit_links(network, meas, np.full(network.n_links, 1.336e-8), heights=thesis.heights,
                             cooperative=False)
    truth = thesis.truth[:, :2]
    z = np.stack([10.0 - truth, truth])  # trial 0: both units mirrored across the room; trial 1: exact
    positions = np.concatenate([z, thesis.heights[None, :, None].repeat(2, 0)], axis=-1)
    start = grid_start(links, np.arange(2), z, positions, None, room=np.array([10.0, 10.0]), step_m=0.25)
    assert np.all(np.linalg.norm(start[0] - truth, axis=-1) <= 0.25)  # within one grid cell of the truth
    assert_allclose(start[1], truth, rtol=0, atol=0)  # cost 0 cannot be beaten
