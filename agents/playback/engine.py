"""The engine seam of the vehicular playback, and its in-process implementation.

Per epoch the coordinator (``coordinator.playback.loop``) is the medium: it moves the vehicles, builds
the epoch's network and draws the measurements. It hands an ``EpochInput`` to a
``PlaybackEngine``, whose job is what the vehicles' agents do:

1. vehicles that left stop their agent (its state is dropped); vehicles that entered start one;
2. each running agent predicts from its previous estimate with its own odometry
   (``agents.playback.odometry.dead_reckon``);
3. an agent without an estimate starts under the street/traffic light it receives best
   (``anchors.initialisation.strongest_led``) once it hears one;
4. every agent runs a bounded number of CSGP iterations (Alg. 5, synchronous schedule), and with
   csgp-ml a few guarded ML refinement rounds (``agents.playback.tracker``), on its own
   measurements with its neighbours' latest broadcast estimates; links of neighbours without an
   estimate are left out.

``LocalPlaybackEngine`` runs all agents in one process, batched over the vehicles. The Zenoh engine
(``coordinator.playback.zenoh_engine``) implements the same two methods with one asyncio agent per
vehicle: ``step_epoch`` publishes the measurements, waits for each running agent's estimate of
that epoch, and starts and stops agents as vehicles enter and leave (liveliness tokens show both).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from agents.playback.odometry import dead_reckon
from agents.playback.tracker import EpochSolver, TrackerOptions, epoch_problem
from anchors.initialisation import strongest_led
from channel.network import Network

__all__ = ["EpochInput", "EpochOutput", "PlaybackEngine", "PlaybackError", "LocalPlaybackEngine"]


@dataclass(frozen=True, eq=False)
class EpochInput:
    """What the medium gives the vehicles in one epoch.

    network : this epoch's hardware (offsets at the known headings) and links.
    measurements : (links,) W noisy RSS of ``network``'s links.
    sigma_w : (links,) W each receiver's noise std of the link, as it knows it: its noise model
        at the measured power (the refinement's weights; constant under Gaussian noise).
    present : (vehicles,) bool, on the road this epoch.
    speed_mps, heading_rad : (vehicles,) each vehicle's own odometry since the previous epoch.
    """

    epoch: int
    time_s: float
    dt_s: float
    network: Network
    measurements: np.ndarray
    sigma_w: np.ndarray
    present: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray


@dataclass(frozen=True, eq=False)
class EpochOutput:
    """estimate : (vehicles, 2) m, NaN where a vehicle has no estimate; started/stopped: indices."""

    estimate: np.ndarray
    started: np.ndarray
    stopped: np.ndarray
    iterations: int


class PlaybackError(RuntimeError):
    """An engine could not finish an epoch (an agent failed or stayed silent); the message names it."""


class PlaybackEngine(Protocol):
    """Runs the vehicles' agents; one call per epoch, in time order."""

    def step_epoch(self, epoch: EpochInput) -> EpochOutput: ...

    def stats(self) -> dict[str, Any] | None:
        """Message and membership counters of a distributed engine, None in-process."""
        ...

    def close(self) -> None: ...


class LocalPlaybackEngine:
    """All vehicles' agents in this process, updated together (synchronous schedule)."""

    def __init__(self, n_vehicles: int, options: TrackerOptions) -> None:
        self.options = options
        self._estimate = np.full((n_vehicles, 2), np.nan)
        self._running = np.zeros(n_vehicles, bool)

    def step_epoch(self, epoch: EpochInput) -> EpochOutput:
        net = epoch.network
        present = np.asarray(epoch.present, bool)
        started, stopped = np.flatnonzero(present & ~self._running), np.flatnonzero(~present & self._running)
        self._running = present.copy()
        has = np.all(np.isfinite(self._estimate), axis=-1)
        self._estimate[~present] = np.nan
        # 2. prediction from the previous estimate with the vehicle's own odometry
        moving = present & has
        self._estimate[moving] = dead_reckon(self._estimate[moving], epoch.speed_mps[moving],
                                             epoch.heading_rad[moving], epoch.dt_s)
        # 3. vehicles without an estimate start under their strongest anchor
        meas = np.asarray(epoch.measurements, float)[None, :]
        hears_anchor = np.zeros(net.n_units, bool)
        hears_anchor[net.link_rx_unit[~net.link_is_coop]] = True
        new = present & ~np.all(np.isfinite(self._estimate), axis=-1) & hears_anchor
        if new.any():
            start = strongest_led(net, meas, dim=2, room=np.zeros(3))[0]
            self._estimate[new] = start[new]
        known = np.all(np.isfinite(self._estimate), axis=-1)
        # 4. the bounded CSGP (csgp-ml) iterations with the neighbours' latest estimates
        problem = epoch_problem(net, epoch.measurements, epoch.sigma_w, known & ~new, self.options)
        rows = np.flatnonzero(known & problem.has_links)
        solver = EpochSolver(problem, rows, np.where(known[:, None], self._estimate, 0.0), new[rows], self.options)
        solver.run()  # the synchronous iterations of every row, in one compiled call (agents.playback.kernel)
        self._estimate[rows] = solver.z[0, rows]
        n_iter = solver.iterations
        return EpochOutput(estimate=self._estimate.copy(), started=started, stopped=stopped, iterations=n_iter)

    def stats(self) -> None:
        return None  # no messages in-process

    def close(self) -> None:
        self._running[:] = False
