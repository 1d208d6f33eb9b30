"""Measurement generation: what the medium hands each unit for one epoch."""

from __future__ import annotations

import numpy as np

from channel.links import link_gains
from channel.network import Network
from channel.noise import NoiseModel, TransformsGains, link_streams

__all__ = ["draw_measurements"]


def draw_measurements(
    network: Network, truth: np.ndarray, noise: NoiseModel, *, seed: int, trials: int, epoch: int = 0
) -> np.ndarray:
    """(trials, links) W noisy RSS of every link at the true positions ``truth`` (units, 3) m.

    Each link's noise comes from its own stream (see ``channel.noise.link_streams``). A noise
    model with its own hardware (``TransformsGains``, e.g. mismatch) supplies the noiseless gains.
    """
    if isinstance(noise, TransformsGains):
        alpha = noise.true_gains(network, np.asarray(truth, dtype=float), seed=seed, trials=trials, epoch=epoch)
    else:
        alpha = np.broadcast_to(link_gains(network, np.asarray(truth, dtype=float)), (trials, network.n_links))
    rngs = link_streams(seed, epoch, network.link_pd, network.link_emitter)
    return noise.sample(np.array(alpha), rngs)
