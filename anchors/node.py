"""An anchor beacon: a fixed LED that keeps announcing its position, orientation, power and
Lambertian order, so that agents learn the ceiling geometry from the network, not from a file.

Transport-free: ``beacon_loop`` calls ``send`` with the beacon every ``period_s``; the coordinator
binds it to the bus (``agents.net.wire.encode_beacon``).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import asdict, dataclass

from channel.network import Network

__all__ = ["Beacon", "beacons_of", "beacon_loop"]


@dataclass(frozen=True)
class Beacon:
    anchor_id: str
    position: list[float]  # m, world
    normal: list[float]  # unit vector n_T
    power_w: float
    order: float  # Lambertian order m

    def as_dict(self) -> dict:
        return asdict(self)


def beacons_of(network: Network) -> list[Beacon]:
    """The beacon of every anchor of ``network``, in emitter order."""
    return [
        Beacon(network.emitter_ids[e], network.emitter_offset[e].tolist(), network.emitter_normal[e].tolist(),
               float(network.emitter_power_w[e]), float(network.emitter_order[e]))
        for e in network.anchor_indices
    ]


async def beacon_loop(beacon: Beacon, send: Callable[[Beacon], None], *, period_s: float = 0.2) -> None:
    """Announce ``beacon`` now and every ``period_s`` until cancelled."""
    while True:
        send(beacon)
        await asyncio.sleep(period_s)
