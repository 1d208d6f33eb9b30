"""csgp-ml's second stage in one agent: the guarded local-ML refinement of its own position.

After the CSGP rounds (Keskin 2018, Alg. 5) each unit refines its estimate on its terms of the
cooperative likelihood, eq. 5.9 (``agents.algorithms.refine``): its own measurements and its
outgoing links, its LEDs into its listeners' PDs. A listener measures such a link and broadcasts
its RSS (with its noise std) in the ``coop`` field of its estimates; the unit keeps the entries of
its own LEDs, once per listener. At the first refinement round it builds its link tables
(``agents.unit_links.build_unit_links`` over ``agents.net.agent_spec.local_network`` with the
outgoing links), in the local engine's order, and from then on each round is one
``refine_step`` of its own row, from the latest positions its neighbours broadcast: the very
update the local driver (``agents.batched.refinement``) makes for that unit.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.algorithms.refine import refine_step
from agents.net.agent_spec import AgentSpec, local_network, refine_options
from agents.unit_links import UnitLinks, build_unit_links

__all__ = ["UnitRefinement"]

Entry = tuple[str, str, float, float]  # pd id, emitter id, rss W, sigma W


class UnitRefinement:
    """One agent's refinement state: what its listeners measured of its LEDs, its tables, its anchor mu."""

    def __init__(self, spec: AgentSpec, rss: Mapping[str, float]) -> None:
        self.spec, self.opts = spec, refine_options(spec.schedule)
        self._mine = {f"{spec.unit}.{led.id}" for led in spec.leds}
        anchors = set(spec.anchors)
        self.coop: list[Entry] = [  # this unit's own cooperative measurements, for its estimates
            (pd, emitter, rss[f"{pd}.{emitter}"], sigma)
            for (pd, emitter), sigma in zip(spec.links, spec.sigma_w) if emitter not in anchors
        ]
        self._heard: dict[str, dict[tuple[str, str], tuple[float, float]]] = {}  # listener -> link -> (rss, sigma)
        self._listeners = {o.unit for o in spec.outgoing}
        self.links: UnitLinks | None = None
        self.mu: np.ndarray | None = None  # (1, 1, dim) the CSGP estimate

    def hear(self, unit: str, coop: tuple[Entry, ...] | None) -> None:
        """A neighbour's ``coop`` entries: keep, once, those of this unit's LEDs."""
        if coop is not None and unit in self._listeners and unit not in self._heard:
            self._heard[unit] = {(pd, e): (rss, sigma) for pd, e, rss, sigma in coop if e in self._mine}

    def start(self, beacons: Mapping[str, Mapping[str, Any]], rss: Mapping[str, float], z: np.ndarray) -> None:
        """Build the link tables and take z (1, 1, dim), the CSGP estimate, as the anchor mu.

        An outgoing link whose RSS never arrived (its listener was gone) is left out of C_j."""
        spec = self.spec
        net, _, local_ids = local_network(spec, beacons, outgoing=True)
        got = [self._heard.get(o.unit, {}).get((o.pd.id, o.emitter)) for o in spec.outgoing]
        values = [rss[f"{pd}.{e}"] for pd, e in spec.links] + [0.0 if g is None else g[0] for g in got]
        sigma = list(spec.sigma_w) + [1.0 if g is None else g[1] for g in got]
        own = np.arange(net.n_links) < len(spec.links)
        sending = ~own & np.array([True] * len(spec.links) + [g is not None for g in got])
        heights = np.full(len(local_ids), spec.height) if spec.dim == 2 else None
        self.links = build_unit_links(net, np.array([values]), np.array([sigma]), heights=heights,
                                      cooperative=spec.cooperative, outgoing=sending, incoming=own)
        self.mu = z.copy()

    def step(self, me: int, z: np.ndarray, positions: np.ndarray, explore: bool) -> np.ndarray:
        """One guarded refinement round of this unit: z (1, 1, dim) -> (1, 1, dim); positions (1, units, 3) m."""
        room = np.asarray(self.spec.room, float)[: self.spec.dim]
        r = refine_step(self.links, np.array([me]), z, self.mu, positions, None, room=room, opts=self.opts,
                        explore=explore)
        return r.x
