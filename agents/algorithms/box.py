"""The box every refined estimate must stay in (csgp-ml's "room").

Indoors it is the room, ``room`` = (dim,) m for the box [0, room] (the thesis's frame). Outdoors
there are no walls and the origin is anywhere: ``room`` = (2, dim) m gives [lo, hi] per axis, and
infinite bounds switch the box test off (the vehicular playback).
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_bounds", "in_box"]


def box_bounds(room: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (dim,) m, of a (dim,) room [0, room] or a (2, dim) box [lo, hi]."""
    room = np.asarray(room, dtype=float)
    if room.ndim == 1:
        return np.zeros_like(room), room
    if room.ndim == 2 and room.shape[0] == 2:
        return room[0], room[1]
    raise ValueError(f"room must be (dim,) or (2, dim), got shape {room.shape}")


def in_box(z: np.ndarray, room: np.ndarray) -> np.ndarray:
    """(...) bool: z (..., dim) lies in the box (bounds included)."""
    lo, hi = box_bounds(room)
    return np.all((z >= lo) & (z <= hi), axis=-1)
