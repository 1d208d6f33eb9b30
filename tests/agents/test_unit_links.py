import numpy as np
import pytest
from numpy.testing import assert_allclose

from agents.unit_links import build_unit_links, link_values
from channel.links import link_gains
from channel.measurements import draw_measurements

SIGMA_W = 1.336e-8


def _links(scenario, dim, *, outgoing=True, trials=1):
    network = scenario.network()
    meas = np.broadcast_to(link_gains(network, scenario.truth), (trials, network.n_links))
    heights = scenario.heights if dim == 2 else None
    return network, build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=heights,
                                     outgoing=outgoing)


@pytest.mark.parametrize("dim", [2, 3])
def test_link_values_gradient_matches_finite_differences(thesis, rng, dim):
    _, links = _links(thesis, dim, trials=3)
    truth = thesis.truth
    z = truth[None, :, :dim] + rng.normal(0, 0.2, (3, 2, dim))
    positions = np.broadcast_to(truth, (3, 2, 3)).copy()
    positions[..., :dim] = z
    rows = np.arange(2)
    v = link_values(links, rows, z, positions)
    h = 1e-6
    for k in range(dim):
        step = np.zeros(dim)
        step[k] = h
        up = links.p_hat - link_values(links, rows, z + step, positions).residual
        down = links.p_hat - link_values(links, rows, z - step, positions).residual
        fd = (up - down) / (2 * h)  # d alpha / d x_j, neighbours fixed (eqs. 5.104-5.105)
        assert_allclose(v.grad[..., k], fd, rtol=1e-6, atol=1e-14)


def test_build_unit_links_gives_each_cooperative_link_to_both_ends(thesis):
    network, links = _links(thesis, 2)
    incoming = links.valid & (links.sign > 0)
    outgoing = links.valid & (links.sign < 0)
    assert sorted(links.link[incoming]) == list(range(network.n_links))
    assert sorted(links.link[outgoing]) == sorted(np.flatnonzero(network.link_is_coop))
    for u, f in zip(*np.nonzero(outgoing)):  # the owner of an outgoing link is its transmitter
        assert network.link_tx_unit[links.link[u, f]] == u


def test_build_unit_links_without_outgoing_or_cooperation(thesis):
    network, own = _links(thesis, 2, outgoing=False)
    assert np.all(own.sign[own.valid] > 0) and own.valid.sum() == network.n_links
    meas = link_gains(network, thesis.truth)[None]
    nc = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=thesis.heights,
                          cooperative=False)
    assert np.all(nc.other_unit[nc.valid] < 0) and nc.valid.sum() == np.count_nonzero(~network.link_is_coop)


def test_noiseless_residuals_vanish_at_the_truth(thesis):
    _, links = _links(thesis, 3)
    v = link_values(links, np.arange(2), thesis.truth[None], thesis.truth[None])
    assert_allclose(v.residual, 0.0, atol=1e-20)
    assert np.all(v.in_view)


def test_link_values_inflates_cooperative_variance_by_neighbour_covariance(thesis):
    _, links = _links(thesis, 2)
    z = thesis.truth[None, :, :2]
    cov = np.broadcast_to(np.diag([0.04, 0.01]), (1, 2, 2, 2))
    known = link_values(links, np.arange(2), z, thesis.truth[None])
    uncertain = link_values(links, np.arange(2), z, thesis.truth[None], cov)
    g = known.grad
    expected = 1.0 / (SIGMA_W**2 + np.einsum("trfi,ij,trfj->trf", g, cov[0, 0], g))  # s_f^2 closed form
    coop = links.other_unit >= 0
    assert_allclose(uncertain.weight[0][coop], expected[0][coop], rtol=1e-12)
    assert_allclose(uncertain.weight[0][~coop], known.weight[0][~coop], rtol=1e-12)


def test_link_values_flags_links_out_of_view(thesis):
    _, links = _links(thesis, 2)
    z = np.array([[[8.0, 6.0], [6.0, 6.0]]])  # V1 beyond V2: V2's LED faces away from V1's PD 2
    v = link_values(links, np.arange(2), z, np.concatenate([z, thesis.heights[None, :, None]], -1))
    assert not np.all(v.in_view[0, 0])


def test_cost_gradient_matches_finite_differences(at_power):
    """The Gauss-Newton right-hand side sum_f w_f r_f grad_f is -1/2 grad C_j (eq. 5.9, unit j's terms)."""
    scenario = at_power(0.3)
    network = scenario.network()
    meas = draw_measurements(network, scenario.truth, scenario.noise_model(), seed=4, trials=3)
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=scenario.heights)
    z = scenario.truth[None, :, :2] + np.random.default_rng(2).normal(0, 0.3, (3, 2, 2))
    positions = np.concatenate([z, scenario.heights[None, :, None].repeat(3, 0)], axis=-1)
    rows = np.arange(2)
    v = link_values(links, rows, z, positions)
    rhs = np.einsum("trf,trf,trfi->tri", v.weight, v.residual, v.grad)
    h = 1e-6
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        fd = (link_values(links, rows, z + step, positions).cost()
              - link_values(links, rows, z - step, positions).cost()) / (2 * h)
        assert_allclose(-0.5 * fd, rhs[..., k], rtol=1e-5)
