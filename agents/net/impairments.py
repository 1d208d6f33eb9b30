"""Receive-side impairments of the estimate channel (scenario [comms]): loss, delay, jitter,
duplication and reordering, drawn from a seeded stream per receiving unit.

Each received message consumes exactly three draws (loss, duplicate, jitter), so the fate of the
k-th message a unit receives depends only on the seed, the unit and k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.net.agent_spec import CommsParams
from channel.streams import RECEIVE_IMPAIRMENTS, stream

__all__ = ["Impairments", "Delivery", "impairment_rng"]

def impairment_rng(seed: int, unit_index: int, incarnation: int = 0) -> np.random.Generator:
    """The receive-side stream of one unit (one per restart, so a rejoin draws afresh)."""
    return stream(seed, RECEIVE_IMPAIRMENTS, unit_index, incarnation)


@dataclass(frozen=True)
class Delivery:
    """What happens to one received message: ``delays_s`` is empty when it is lost."""

    delays_s: tuple[float, ...]

    @property
    def lost(self) -> bool:
        return not self.delays_s


class Impairments:
    """Decides the delivery of each message; FIFO per sender unless ``reorder``."""

    def __init__(self, comms: CommsParams, rng: np.random.Generator) -> None:
        self.comms = comms
        self.rng = rng
        self._last_due: dict[str, float] = {}

    @property
    def active(self) -> bool:
        c = self.comms
        return bool(c.loss or c.delay_ms or c.jitter_ms or c.duplicate)

    def decide(self, sender: str, now_s: float) -> Delivery:
        c = self.comms
        u_loss, u_dup, u_jit = self.rng.random(3)
        if u_loss < c.loss:
            return Delivery(())
        copies = 2 if u_dup < c.duplicate else 1
        due = now_s + (c.delay_ms + c.jitter_ms * u_jit) / 1000.0
        if not c.reorder:
            due = max(due, self._last_due.get(sender, 0.0))
            self._last_due[sender] = due
        return Delivery(tuple(max(0.0, due - now_s) for _ in range(copies)))
