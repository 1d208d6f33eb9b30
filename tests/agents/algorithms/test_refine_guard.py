import numpy as np
import pytest

from agents.algorithms.refine import local_covariance, nonlinearity
from agents.algorithms.refine_guard import guard, guard_tests
from agents.sets import with_heights
from agents.unit_links import build_unit_links, link_values
from channel.links import link_gains

SIGMA_W = 1.336e-8
ROOM = np.array([10.0, 10.0])


def _verdict(scenario, x, mu, *, keep=None, cooperative=True):
    """guard_tests for candidate x (1, units, 2) from mu, noiseless measurements, neighbours at the truth."""
    network = scenario.network()
    if keep is not None:
        network = network.subset_links(keep)
    meas = link_gains(network, scenario.truth)[None]
    links = build_unit_links(network, meas, np.full(network.n_links, SIGMA_W), heights=scenario.heights,
                             cooperative=cooperative)
    rows = np.arange(2)
    positions = scenario.truth[None]
    at_x, at_mu = link_values(links, rows, x, positions), link_values(links, rows, mu, positions)
    curved = nonlinearity(links, rows, x, positions, None, at_x, local_covariance(at_x), 2.0)
    tests = guard_tests(x, mu, at_x, at_mu, curved, room=ROOM)
    return tests, guard(x, mu, at_x, at_mu, curved, room=ROOM)


def test_guard_accepts_a_refinement_onto_the_truth(thesis):
    truth = thesis.truth[None, :, :2]
    tests, ok = _verdict(thesis, truth, truth + 0.3)
    assert ok.all(), tests


@pytest.mark.parametrize(
    "shift, failing",
    [
        ([[-3.0, 0.0], [0.0, 0.0]], "in_room"),  # V1 through the wall
        ([[6.0, 1.0], [0.0, 0.0]], "in_view"),  # V1 beyond V2: V2's LED no longer faces V1's PD 2
        ([[np.nan, 0.0], [0.0, 0.0]], "finite"),
    ],
)
def test_guard_rejects_a_constructed_bad_refinement(thesis, shift, failing):
    truth = thesis.truth[None, :, :2]
    x = truth + np.array(shift)[None]
    tests, ok = _verdict(thesis, x, truth + 0.3)
    assert not tests[failing][0, 0] and not ok[0, 0]
    assert ok[0, 1]


def test_guard_rejects_a_refinement_that_raises_the_cost(thesis):
    truth = thesis.truth[None, :, :2]
    tests, ok = _verdict(thesis, truth + 0.5, truth)  # from the (noiseless) optimum to a worse point
    assert not tests["cost_decreased"].any() and not ok.any()


def test_guard_rejects_a_unit_its_links_cannot_fix(thesis):
    network = thesis.network()
    names = network.link_names()
    keep = np.array([not (n.startswith("V1.") and not n.endswith("L1")) for n in names])  # V1 hears L1 only
    truth = thesis.truth[None, :, :2]
    tests, ok = _verdict(thesis, truth, truth + 0.3, keep=keep, cooperative=False)
    assert not tests["well_conditioned"][0, 0] and not ok[0, 0]
    assert ok[0, 1]


@pytest.mark.parametrize("power_w, linear", [(0.01, False), (10.0, True)])
def test_guard_locally_linear_only_at_high_snr(at_power, power_w, linear):
    scenario = at_power(power_w)
    truth = scenario.truth[None, :, :2]
    tests, _ = _verdict(scenario, truth, truth + 0.01, cooperative=False)
    assert np.all(tests["locally_linear"] == linear)
