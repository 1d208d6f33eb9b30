"""What an agent knows about the units whose LEDs it hears: their recent estimates by iteration,
whether they are alive (liveliness), and when their cooperative sets must be dropped.

A neighbour that leaves (liveliness DELETE: crash at once, freeze after the lease) keeps its last
estimate for ``staleness_s``; after that its cooperative functions are dropped until it is back
and has published again (staleness and rejoin, see docs/distributed.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Neighbour", "NeighbourTable"]

_KEEP_ITERATIONS = 4  # the schedules need x^(n) and x^(n+1); keep a little more for reordering


@dataclass
class Neighbour:
    id: str
    index: int  # global unit index
    local: int  # index in the agent's local network
    estimates: dict[int, np.ndarray] = field(default_factory=dict)  # iteration -> (3,) m
    latest_iter: int = -1
    alive: bool = True
    gone_since_s: float | None = None
    used: np.ndarray | None = None  # the estimate the last update used

    def store(self, iteration: int, x: np.ndarray, prev: np.ndarray | None) -> bool:
        """Record an estimate (and the one before it); False if it brings nothing new."""
        added = iteration not in self.estimates
        if added:
            self.estimates[iteration] = x
        if prev is not None and iteration >= 1 and iteration - 1 not in self.estimates:
            self.estimates[iteration - 1] = prev
            added = True
        self.latest_iter = max(self.latest_iter, iteration)
        for old in [k for k in self.estimates if k < self.latest_iter - _KEEP_ITERATIONS]:
            del self.estimates[old]
        return added

    def latest(self) -> np.ndarray | None:
        return self.estimates.get(self.latest_iter)


class NeighbourTable:
    """All neighbours of one agent, keyed by unit id."""

    def __init__(self, neighbours: list[tuple[str, int, int]], staleness_s: float) -> None:
        self.by_id = {uid: Neighbour(uid, index, local) for uid, index, local in neighbours}
        self.ids = frozenset(self.by_id)  # who may send this agent estimates
        self.staleness_s = staleness_s

    def __contains__(self, uid: str) -> bool:
        return uid in self.by_id

    def __iter__(self):
        return iter(self.by_id.values())

    def set_alive(self, uid: str, alive: bool, now_s: float) -> None:
        nb = self.by_id.get(uid)
        if nb is None or nb.alive == alive:
            return
        nb.alive = alive
        nb.gone_since_s = None if alive else now_s

    def dropped(self, now_s: float) -> frozenset[int]:
        """Local indices whose cooperative sets are out: never heard, or gone for too long."""
        return frozenset(
            nb.local for nb in self
            if nb.latest_iter < 0 or (not nb.alive and nb.gone_since_s is not None
                                      and now_s - nb.gone_since_s > self.staleness_s)
        )
