"""Links of a network: which PD hears which emitter, and the noiseless gains over all links.

Connectivity is either explicit (a scenario's ``hears`` lists) or derived from the fields of view
(both ends within their FOV half-angle of the line between them). ``link_gains`` and
``link_gain_gradients`` evaluate eqs. 5.5-5.6 and 5.104-5.105 for every link at once, batched over
leading (trial) axes.
"""

from __future__ import annotations

import numpy as np

from channel.lambertian import los_gain, los_gain_gradient
from channel.network import Network

__all__ = ["link_vectors", "link_gains", "link_gain_gradients", "links_in_fov", "links_in_view"]


def link_vectors(network: Network, x: np.ndarray) -> np.ndarray:
    """(..., links, 3) m: d = PD position - emitter position, for unit positions x (..., units, 3)."""
    rx = network.pd_positions(x)[..., network.link_pd, :]
    tx = network.emitter_positions(x)[..., network.link_emitter, :]
    return rx - tx


def _link_params(network: Network):
    e, p = network.link_emitter, network.link_pd
    return (
        network.emitter_normal[e],
        network.pd_normal[p],
        network.emitter_order[e],
        network.emitter_power_w[e],
        network.pd_area_m2[p],
    )


def link_gains(network: Network, x: np.ndarray) -> np.ndarray:
    """(..., links) W noiseless received powers alpha at unit positions x (..., units, 3)."""
    return los_gain(link_vectors(network, x), *_link_params(network))


def link_gain_gradients(network: Network, x: np.ndarray) -> np.ndarray:
    """(..., links, 3) W/m gradient of each link's alpha w.r.t. d (eqs. 5.104-5.105)."""
    return los_gain_gradient(link_vectors(network, x), *_link_params(network))


def links_in_view(network: Network, x: np.ndarray) -> np.ndarray:
    """(..., links) bool: the PD faces the emitter and the emitter faces the PD."""
    d = link_vectors(network, x)
    n_t, n_r = network.emitter_normal[network.link_emitter], network.pd_normal[network.link_pd]
    return (np.einsum("...i,...i->...", d, n_t) > 0) & (np.einsum("...i,...i->...", d, n_r) < 0)


def links_in_fov(
    network: Network, x: np.ndarray, pd_fov_rad: np.ndarray, emitter_fov_rad: np.ndarray
) -> np.ndarray:
    """(links,) bool for the candidate links of ``network`` at positions x (units, 3).

    A link exists when the emitter lies within the PD's FOV half-angle and the PD within the
    emitter's half-angle; links from a unit's LEDs to its own PDs never exist.
    """
    d = link_vectors(network, x)
    dist = np.linalg.norm(d, axis=-1)
    n_t, n_r = network.emitter_normal[network.link_emitter], network.pd_normal[network.link_pd]
    safe = np.where(dist > 0, dist, 1.0)
    cos_tx = np.einsum("...i,...i->...", d, n_t) / safe
    cos_rx = -np.einsum("...i,...i->...", d, n_r) / safe
    own = network.link_tx_unit == network.link_rx_unit
    return (
        (dist > 0)
        & (cos_tx > np.cos(emitter_fov_rad[network.link_emitter]))
        & (cos_rx > np.cos(pd_fov_rad[network.link_pd]))
        & ~own
    )
