import numpy as np
import pytest

from channel.fisher import crlb_per_unit
from channel.vehicular.fleet_bounds import crlb_by_component
from channel.network import Network


def _random_network(rng, units=9, anchors=6):
    """Anchors on a ceiling, units with one PD and one LED, links at random (two coop chains)."""
    pairs = [(p, e) for p in range(units) for e in range(anchors) if rng.random() < 0.4]
    chains = [(0, 1), (1, 2), (3, 4), (5, 6), (6, 7), (7, 5)]  # PD of unit a hears the LED of unit b
    pairs += [(a, anchors + b) for a, b in chains]
    return Network(
        unit_ids=tuple(f"U{j}" for j in range(units)),
        emitter_ids=tuple(f"L{i}" for i in range(anchors)) + tuple(f"U{j}.led" for j in range(units)),
        emitter_unit=np.r_[np.full(anchors, -1), np.arange(units)],
        emitter_offset=np.r_[np.c_[rng.uniform(0, 10, (anchors, 2)), np.full(anchors, 5.0)],
                             np.tile([0.1, 0.0, 0.2], (units, 1))],
        emitter_normal=np.r_[np.tile([0, 0, -1.0], (anchors, 1)), rng.normal(size=(units, 3)) + [0, 0, 2]],
        emitter_power_w=np.ones(anchors + units), emitter_order=np.ones(anchors + units),
        pd_unit=np.arange(units), pd_offset=np.zeros((units, 3)), pd_normal=np.tile([0.1, 0.2, 1.0], (units, 1)),
        pd_area_m2=np.full(units, 1e-4), link_pd=[p for p, _ in pairs], link_emitter=[e for _, e in pairs],
    )


@pytest.mark.parametrize("cooperative", [True, False])
def test_crlb_by_component_equals_dense_bound(rng, cooperative):
    for _ in range(5):
        net = _random_network(rng)
        x = np.c_[rng.uniform(1, 9, (net.n_units, 2)), np.full(net.n_units, 1.0)]
        sigma = rng.uniform(0.5e-8, 2e-8, net.n_links)
        dense = crlb_per_unit(net, x, sigma, dim=2, cooperative=cooperative)
        sparse = crlb_by_component(net, x, sigma, dim=2, cooperative=cooperative)
        assert np.array_equal(np.isinf(dense), np.isinf(sparse))
        np.testing.assert_allclose(sparse[np.isfinite(dense)], dense[np.isfinite(dense)], rtol=1e-8)


def test_crlb_by_component_unit_without_links_is_infinite(rng):
    net = _random_network(rng)
    keep = net.link_rx_unit != 8
    net = net.subset_links(keep)
    x = np.c_[rng.uniform(1, 9, (net.n_units, 2)), np.full(net.n_units, 1.0)]
    assert np.isinf(crlb_by_component(net, x, np.full(net.n_links, 1e-8))[8])
