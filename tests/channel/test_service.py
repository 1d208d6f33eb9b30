"""The medium: each unit gets exactly its own links' draws of the shared link streams."""

import asyncio

import numpy as np
from numpy.testing import assert_array_equal

from channel.measurements import draw_measurements
from channel.service import Medium
from coordinator.scenario.shipped import DEFAULT_SCENARIO
from coordinator.scenario.model import load_scenario


def test_medium_gives_each_unit_its_links_of_the_engine_draw():
    sc = load_scenario(DEFAULT_SCENARIO)
    net = sc.network()
    medium = Medium(net, sc.truth, sc.noise_model(), seed=5)
    full = draw_measurements(net, sc.truth, sc.noise_model(), seed=5, trials=1)[0]
    seen = []
    for j, unit in enumerate(net.unit_ids):
        names, rss = medium.measurements(unit)
        mine = np.flatnonzero(net.link_rx_unit == j)
        assert_array_equal(rss, full[mine])
        assert len(names) == len(mine) and all(n.count(".") >= 1 for n in names)
        seen += list(mine)
    assert sorted(seen) == list(range(net.n_links))


async def test_medium_serve_answers_known_units_only():
    sc = load_scenario(DEFAULT_SCENARIO)
    medium = Medium(sc.network(), sc.truth, sc.noise_model(), seed=1)
    q, sent = asyncio.Queue(), []
    for unit in ("V9", "V2"):
        q.put_nowait(unit)
    task = asyncio.ensure_future(medium.serve(q, lambda u, epoch, m: sent.append(u)))
    await asyncio.sleep(0.01)
    task.cancel()
    assert sent == ["V2"] and medium.requests == 1
