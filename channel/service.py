"""The optical medium as a service: the only node that knows the ground truth.

It draws every link's RSS for an epoch (``channel.measurements.draw_measurements``, the same
streams as the in-process engine) and hands each unit only its own links, named
"<pd id>.<emitter id>". It is transport-free: the coordinator binds ``serve`` to the bus (keys
and message encoding live in ``agents.net.wire``, above this layer).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import numpy as np

from channel.measurements import draw_measurements
from channel.network import Network
from channel.noise import NoiseModel

__all__ = ["Medium", "UnitMeasurements"]

UnitMeasurements = tuple[list[str], list[float]]


class Medium:
    """Measurements of every unit of one run, per epoch (drawn on first request, then kept)."""

    def __init__(self, network: Network, truth: np.ndarray, noise: NoiseModel, *, seed: int) -> None:
        self.network, self.truth, self.noise, self.seed = network, np.asarray(truth, float), noise, seed
        self._epochs: dict[int, np.ndarray] = {}
        self.requests = 0

    def measurements(self, unit: str, epoch: int = 0) -> UnitMeasurements:
        """(link names, RSS in W) of the links into ``unit``'s PDs, in global link order."""
        net = self.network
        if epoch not in self._epochs:
            self._epochs[epoch] = draw_measurements(net, self.truth, self.noise, seed=self.seed, trials=1,
                                                    epoch=epoch)[0]
        j = net.unit_ids.index(unit)
        mine = np.flatnonzero(net.link_rx_unit == j)
        names = [f"{net.pd_ids[net.link_pd[n]]}.{net.emitter_ids[net.link_emitter[n]]}" for n in mine]
        return names, self._epochs[epoch][mine].tolist()

    async def serve(self, requests: asyncio.Queue[str], send: Callable[[str, int, UnitMeasurements], None]) -> None:
        """Answer every unit id put on ``requests`` (a unit appeared) with its epoch-0 measurements."""
        while True:
            unit = await requests.get()
            if unit in self.network.unit_ids:
                self.requests += 1
                send(unit, 0, self.measurements(unit))
