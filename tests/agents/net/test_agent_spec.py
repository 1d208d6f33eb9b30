"""AgentSpec on the wire, and the local network: one unit's sets equal its row of the global sets."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from agents.net.agent_spec import AgentSpec, local_network
from agents.sets import build_sets
from agents.net.wire import WireError, pack, unpack
from anchors.node import beacons_of
from channel.measurements import draw_measurements
from coordinator.distributed.agent_specs import agent_specs
from coordinator.scenario.shipped import DEFAULT_SCENARIO
from coordinator.scenario.model import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(DEFAULT_SCENARIO)


def _specs(sc, cooperative=True):
    x0 = np.zeros((len(sc.unit_ids), sc.dimension))
    return agent_specs(sc, x0, algorithm="csgp", cooperative=cooperative, seed=sc.seed)


def test_agent_spec_round_trips_through_msgpack(scenario):
    for spec in _specs(scenario).values():
        assert AgentSpec.from_wire(unpack(pack(spec.to_wire()))) == spec


def _ml_specs(sc):
    meas = draw_measurements(sc.network(), sc.truth, sc.noise_model(), seed=sc.seed, trials=1)[0]
    x0 = np.zeros((len(sc.unit_ids), sc.dimension))
    return agent_specs(sc, x0, algorithm="csgp-ml", cooperative=True, seed=sc.seed, measurements=meas)


def test_csgp_ml_spec_round_trips_and_names_the_units_outgoing_links(scenario):
    specs, net = _ml_specs(scenario), scenario.network()
    for j, spec in enumerate(specs.values()):
        assert AgentSpec.from_wire(unpack(pack(spec.to_wire()))) == spec
        out = np.flatnonzero(net.link_tx_unit == j)
        assert [(o.unit, o.pd.id, o.emitter) for o in spec.outgoing] == [
            (net.unit_ids[net.link_rx_unit[n]], net.pd_ids[net.link_pd[n]], net.emitter_ids[net.link_emitter[n]])
            for n in out]
        assert len(spec.sigma_w) == len(spec.links) and spec.projection == "csgp"
        local, me, ids = local_network(spec, {b.anchor_id: b.as_dict() for b in beacons_of(net)}, outgoing=True)
        assert local.n_links == len(spec.links) + len(out) and set(ids) == {spec.unit} | {u for u, _ in spec.peers()}


@pytest.mark.parametrize("field, value, match", [
    ("sigma_w", [1e-8], "sigma_w"), ("room", [1.0, 2.0], "room"), ("schedule", "asynchronous", "in rounds"),
    ("outgoing", [{"unit": "V2", "index": 1, "pd": {"id": "a", "offset": [0.0] * 3, "normal": [0.0, 0.0, 1.0],
                                                    "area_m2": 1e-4}, "emitter": "V2.led1"}], "own LEDs"),
    ("outgoing", [{"unit": "V2"}], "outgoing"),
])
def test_csgp_ml_spec_from_wire_rejects_bad_fields(scenario, field, value, match):
    m = _ml_specs(scenario)["V1"].to_wire()
    m[field] = value
    with pytest.raises(WireError, match=match):
        AgentSpec.from_wire(unpack(pack(m)))


@pytest.mark.parametrize("field, value, match", [
    ("algorithm", "mle", "algorithm"), ("dim", 4, "dim"), ("links", [["pd9", "L1"]], "unknown PD"),
    ("x0", [float("nan"), 0.0], "finite"), ("comms", 3, "comms"),
])
def test_agent_spec_from_wire_rejects_bad_fields(scenario, field, value, match):
    m = next(iter(_specs(scenario).values())).to_wire()
    m[field] = value
    with pytest.raises(WireError, match=match):
        AgentSpec.from_wire(unpack(pack(m)))


@pytest.mark.parametrize("cooperative", [True, False])
def test_local_network_sets_equal_the_global_row(scenario, cooperative):
    net = scenario.network()
    rss = draw_measurements(net, scenario.truth, scenario.noise_model(), seed=3, trials=1)
    full = build_sets(net, rss, heights=scenario.heights, cooperative=cooperative)
    beacons = {b.anchor_id: b.as_dict() | {"order": b.order} for b in beacons_of(net)}
    for j, spec in enumerate(_specs(scenario, cooperative).values()):
        local, me, ids = local_network(spec, beacons)
        mine = np.flatnonzero((net.link_rx_unit == j) & (cooperative | ~net.link_is_coop))
        sets = build_sets(local, rss[:, mine], heights=np.full(len(ids), spec.height), cooperative=cooperative)
        n = int(full.valid[j].sum())
        assert sets.valid[me].sum() == n
        assert_array_equal(sets.c0[0, me, :n], full.c0[0, j, :n])
        assert_array_equal(sets.k[me, :n], full.k[j, :n])
        np.testing.assert_allclose(sets.src_point[me, :n], full.src_point[j, :n], rtol=0, atol=1e-15)
        assert [ids[i] for i in sets.src_unit[me, :n][sets.coop[me, :n]]] == \
               [net.unit_ids[i] for i in full.src_unit[j, :n][full.coop[j, :n]]]
