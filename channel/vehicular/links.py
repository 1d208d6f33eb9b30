"""Connectivity of a moving fleet, recomputed every epoch: FOVs, range, blocking (thesis Sec. 5.1.3.2).

A PD hears an emitter (a street or traffic light, or another vehicle's lamp) when
- both ends are present (vehicles that have left or not yet entered carry no links),
- the emitter lies within the PD's FOV half-angle and the PD within the emitter's half-angle
  (the same rule as ``channel.links.links_in_fov``), a unit never hears its own lamps,
- the distance is at most ``range_m`` (beyond it the signal is below the detection threshold),
- and, with ``blocking``, the segment between them passes through no other vehicle's box
  (``channel.vehicular.blocking.segments_hit_boxes``; the two end vehicles are excluded).
"""

from __future__ import annotations

import numpy as np

from channel.vehicular.blocking import segment_box_pairs_hit
from channel.network import Network
from channel.vehicular.vehicles import Fleet

__all__ = ["epoch_network"]


def epoch_network(
    fleet: Fleet, centre_xy: np.ndarray, yaw_rad: np.ndarray, *, range_m: float, blocking: bool = True
) -> tuple[Network, int]:
    """The network of one epoch and the number of links cut by blocking.

    centre_xy : (vehicles, 2) m box centres, NaN for absent vehicles; yaw_rad : (vehicles,) rad.
    """
    centre_xy = np.asarray(centre_xy, float)
    present = np.all(np.isfinite(centre_xy), axis=-1)
    geometry = fleet.network(yaw_rad, [], [])
    x = fleet.positions(np.where(present[:, None], centre_xy, 0.0))
    pd_pos, em_pos = geometry.pd_positions(x), geometry.emitter_positions(x)
    em_unit = fleet.emitter_unit
    usable = present[fleet.pd_unit][:, None] & ((em_unit < 0) | present[np.maximum(em_unit, 0)])[None, :]
    usable &= fleet.pd_unit[:, None] != em_unit[None, :]
    d = pd_pos[:, None, :] - em_pos[None, :, :]  # (pds, emitters, 3) from the emitter to the PD
    dist = np.linalg.norm(d, axis=-1)
    safe = np.where(dist > 0, dist, 1.0)
    cos_tx = np.einsum("pei,ei->pe", d, geometry.emitter_normal) / safe
    cos_rx = -np.einsum("pei,pi->pe", d, geometry.pd_normal) / safe
    ok = usable & (dist > 0) & (dist <= range_m)
    ok &= (cos_tx > np.cos(fleet.emitter_fov_rad)[None, :]) & (cos_rx > np.cos(fleet.pd_fov_rad)[:, None])
    link_pd, link_emitter = np.nonzero(ok)
    n_blocked = 0
    if blocking and len(link_pd):
        cut = _blocked(fleet, centre_xy, yaw_rad, present, em_pos[link_emitter], pd_pos[link_pd],
                       fleet.pd_unit[link_pd], em_unit[link_emitter])
        n_blocked = int(cut.sum())
        link_pd, link_emitter = link_pd[~cut], link_emitter[~cut]
    return fleet.network(yaw_rad, link_pd, link_emitter), n_blocked


def _blocked(fleet: Fleet, centre_xy, yaw_rad, present, start, end, rx_unit, tx_unit) -> np.ndarray:
    """(links,) bool: some other present vehicle's box cuts the segment start -> end.

    Only (segment, box) pairs whose planar bounding boxes overlap go through the slab test.
    """
    boxes = np.flatnonzero(present)
    reach = np.hypot(fleet.half_size[boxes, 0], fleet.half_size[boxes, 1])  # footprint circle radius
    lo, hi = np.minimum(start, end)[:, None, :2], np.maximum(start, end)[:, None, :2]
    c = centre_xy[boxes][None]
    near = np.all((c + reach[None, :, None] > lo) & (c - reach[None, :, None] < hi), axis=-1)
    near &= (boxes[None, :] != rx_unit[:, None]) & (boxes[None, :] != tx_unit[:, None])
    near &= np.minimum(start[:, 2], end[:, 2])[:, None] < 2 * fleet.half_size[boxes, 2][None]  # below the roof
    seg, b = np.nonzero(near)
    box = boxes[b]
    centre = np.column_stack([centre_xy[box], fleet.half_size[box, 2]])
    hit = segment_box_pairs_hit(start[seg], end[seg], centre, fleet.half_size[box],
                                np.nan_to_num(np.asarray(yaw_rad, float)[box]))
    cut = np.zeros(len(start), bool)
    cut[seg[hit]] = True
    return cut
