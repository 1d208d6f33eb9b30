"""Line-of-sight blocking of optical links by vehicle bodies: a vectorised segment-box slab test.

A vehicle body is an oriented box: centre c (3,), half sizes h (3,) along its body axes (forward,
left, up) and a yaw psi about the world z axis. A link segment s -> e is blocked by the box when
the segment, written in the box frame as p(t) = s' + t (e' - s'), t in [0, 1], enters the box's
interior. Slab method (Kay and Kajiya 1986; Williams et al. 2005 "An efficient and robust ray-box
intersection algorithm"): per axis the segment is inside the slab |p_i| < h_i for t in
[t_near_i, t_far_i]; the segment meets the box iff max_i t_near_i < min_i t_far_i and that
interval overlaps [0, 1]. Touching a face or an edge does not block (open box), so a PD mounted
on a body surface is never blocked by its own body; callers also exclude the two end vehicles.
"""

from __future__ import annotations

import numpy as np

__all__ = ["segments_hit_boxes", "segment_box_pairs_hit"]


def segments_hit_boxes(
    start: np.ndarray, end: np.ndarray, centre: np.ndarray, half_size: np.ndarray, yaw_rad: np.ndarray
) -> np.ndarray:
    """(segments, boxes) bool: segment k passes through the interior of box b.

    start, end : (segments, 3) m world points; centre : (boxes, 3) m; half_size : (boxes, 3) m;
    yaw_rad : (boxes,) rotation of each box's forward axis from world +x, counter-clockwise.
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    centre, half = np.asarray(centre, float), np.asarray(half_size, float)
    seg, box = np.meshgrid(np.arange(len(start)), np.arange(len(centre)), indexing="ij")
    return segment_box_pairs_hit(start[seg], end[seg], centre[box], half[box], np.asarray(yaw_rad, float)[box])


def segment_box_pairs_hit(
    start: np.ndarray, end: np.ndarray, centre: np.ndarray, half_size: np.ndarray, yaw_rad: np.ndarray
) -> np.ndarray:
    """(...) bool for matched pairs: start, end, centre, half_size (..., 3), yaw_rad (...)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    # box frame: rotate the world offsets by -yaw about z (x' = c x + s y, y' = -s x + c y)
    rel = start - centre
    seg = end - start
    local_s = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]], -1)
    local_d = np.stack([c * seg[..., 0] + s * seg[..., 1], -s * seg[..., 0] + c * seg[..., 1], seg[..., 2]], -1)
    parallel = local_d == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half_size - local_s) / local_d  # slab entry/exit parameters per axis
        t2 = (half_size - local_s) / local_d
    inside_slab = np.abs(local_s) < half_size  # a parallel segment is in the slab for all t or none
    t_near = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2)).max(axis=-1)
    t_far = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2)).min(axis=-1)
    return (t_near < t_far) & (t_far > 0.0) & (t_near < 1.0)
