"""Initial estimates from the anchors alone (thesis Sec. 5.5.2).

The thesis puts each unit "at the position of the closest LED on the ceiling which is connected
to the corresponding VLC unit". Closeness needs the true position, so ``closest_connected_led``
is an oracle, kept to reproduce the thesis. [vlpnet's choice: Sec. 5.5.2 does not break ties] A
tie (VLC 1 is equidistant from LED 1 and LED 2) goes to the stronger noiseless received power,
which picks LED 1 for VLC 1.
``strongest_led`` is what a real unit can do: start under the ceiling LED it receives best.

Only (x, y) of the LED are used; in 3-D runs [choice] the initial height is half the room height,
since starting on the ceiling would put the PD on the LED (r = 0). A unit with no ceiling link
starts at the centre of the room.
"""

from __future__ import annotations

import numpy as np

from channel.links import link_gains
from channel.network import Network

__all__ = ["closest_connected_led", "strongest_led", "pose_start", "INITIALISERS", "POSE_INITIALISERS"]


def _place(network: Network, choice: np.ndarray, dim: int, room: np.ndarray) -> np.ndarray:
    """Positions (..., units, dim) under the chosen anchor emitters (-1 = room centre)."""
    room = np.asarray(room, float)
    led_xy = network.emitter_offset[np.where(choice >= 0, choice, 0), :2]
    xy = np.where((choice >= 0)[..., None], led_xy, room[:2] / 2.0)
    if dim == 2:
        return xy
    return np.concatenate([xy, np.full((*xy.shape[:-1], 1), room[2] / 2.0)], axis=-1)


def _ceiling_mask(network: Network) -> np.ndarray:
    """(units, links) True where the link is a ceiling link into that unit."""
    ceiling = ~network.link_is_coop
    return (network.link_rx_unit[None, :] == np.arange(network.n_units)[:, None]) & ceiling[None, :]


def closest_connected_led(network: Network, truth: np.ndarray, *, dim: int, room: np.ndarray) -> np.ndarray:
    """(units, dim) the thesis' start: the connected ceiling LED closest to each true position."""
    mask = _ceiling_mask(network)
    anchor_pos = network.emitter_offset[network.link_emitter]  # (links, 3), valid for ceiling links
    dist = np.linalg.norm(truth[:, None, :] - anchor_pos[None], axis=-1)
    dist = np.where(mask, dist, np.inf)
    strength = np.where(mask, link_gains(network, truth)[None, :], -np.inf)
    # lexicographic: smallest distance (to 1e-9 m), then the largest noiseless power
    nearest = np.isclose(dist, dist.min(axis=1, keepdims=True), rtol=0, atol=1e-9) & mask
    best_link = np.argmax(np.where(nearest, strength, -np.inf), axis=1)
    choice = np.where(mask.any(axis=1), network.link_emitter[best_link], -1)
    return _place(network, choice, dim, room)


def strongest_led(network: Network, measurements: np.ndarray, *, dim: int, room: np.ndarray) -> np.ndarray:
    """(trials, units, dim): under the connected ceiling LED with the largest measured power."""
    mask = _ceiling_mask(network)
    power = np.where(mask[None], np.asarray(measurements)[:, None, :], -np.inf)  # (trials, units, links)
    best_link = np.argmax(power, axis=-1)
    choice = np.where(mask.any(axis=1)[None], network.link_emitter[best_link], -1)
    return _place(network, choice, dim, room)


def pose_start(estimator, problem, measurements: np.ndarray, *, rng: np.random.Generator, dim: int) -> np.ndarray:
    """(trials, dim) a unit's start from a single-receiver pose estimator on its ceiling links.

    estimator : an ``anchors.estimators`` PoseEstimator; measurements : (trials, pds, leds) W.
    A trial flagged DEGENERATE starts at the centre of the room.
    """
    from anchors.estimators.base import Status

    result = estimator.estimate(measurements, problem, rng=rng)
    x = np.where((result.status == Status.DEGENERATE)[:, None], problem.room / 2.0, result.x[:, 0])
    return x[:, :dim]


INITIALISERS = ("closest-led", "strongest-led", "rss-ml", "spo", "pass")
# [algorithm] init -> (pose estimator, orientation unknown?): "rss-ml" is the position-only RSS ML
# with the unit's orientation known; "spo" and "pass" estimate the orientation too (seeds 001, 002).
POSE_INITIALISERS = {"rss-ml": ("spo-baseline", False), "spo": ("spo-ipm", True), "pass": ("pass", True)}
