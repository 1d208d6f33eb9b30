"""CRLBs of a large, sparsely linked fleet, one connected component at a time (eqs. 5.11-5.12).

The Fisher information of eq. 5.12 couples two units only through a cooperative link between
them, so J is block diagonal over the connected components of the cooperative link graph, and
[J^-1]_jj only needs unit j's component. The blocks are assembled directly from the links
(receiver block +g g^T/sigma^2, transmitter block +g g^T/sigma^2, cross blocks -g g^T/sigma^2 for
a cooperative link; the same terms as ``channel.fisher.fisher_information``), components of equal
size are inverted together (``channel.fisher.crlb_from_information``). Units without links get an
infinite bound. This keeps a 500-vehicle trace cheap where the dense (units*dim)^2 matrix is not.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from channel.fisher import crlb_from_information
from channel.links import link_gain_gradients
from channel.network import Network

__all__ = ["crlb_by_component"]


def crlb_by_component(
    network: Network, x: np.ndarray, sigma_w: np.ndarray, *, dim: int = 2, cooperative: bool = True
) -> np.ndarray:
    """(units,) m: the same bound as ``channel.fisher.crlb_per_unit``, by connected component."""
    n = network.n_units
    out = np.full(n, np.inf)
    keep = np.ones(network.n_links, bool) if cooperative else ~network.link_is_coop
    if not keep.any():
        return out
    grad = link_gain_gradients(network, x)[keep, :dim]
    w = 1.0 / np.asarray(sigma_w, float)[keep] ** 2
    outer = w[:, None, None] * grad[:, :, None] * grad[:, None, :]  # eq. 5.12 term of each link
    rx, tx = network.link_rx_unit[keep], network.link_tx_unit[keep]
    coop = tx >= 0
    graph = coo_matrix((np.ones(coop.sum()), (rx[coop], tx[coop])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    linked = np.zeros(n, bool)
    linked[rx] = True
    # position of every unit inside its component, and the component sizes
    order = np.argsort(label, kind="stable")
    sizes = np.bincount(label, minlength=label.max() + 1)
    slot = np.empty(n, np.intp)
    slot[order] = np.arange(n) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    for size in np.unique(sizes[np.unique(label[linked])]):
        comps = np.flatnonzero(sizes == size)
        comps = comps[np.isin(comps, label[linked])]
        index = -np.ones(len(sizes), np.intp)
        index[comps] = np.arange(len(comps))
        J = np.zeros((len(comps), size, size, dim, dim))
        mine = index[label[rx]] >= 0
        c, r = index[label[rx[mine]]], slot[rx[mine]]
        np.add.at(J, (c, r, r), outer[mine])
        m2 = mine & coop
        c, r, t = index[label[rx[m2]]], slot[rx[m2]], slot[tx[m2]]
        np.add.at(J, (c, t, t), outer[m2])
        np.add.at(J, (c, r, t), -outer[m2])
        np.add.at(J, (c, t, r), -outer[m2])
        bound = crlb_from_information(J.transpose(0, 1, 3, 2, 4).reshape(len(comps), size * dim, size * dim), dim=dim)
        units = np.flatnonzero(np.isin(label, comps))
        out[units] = bound[index[label[units]], slot[units]]
    return np.where(linked | (cooperative & np.isin(np.arange(n), tx[coop])), out, np.inf)
