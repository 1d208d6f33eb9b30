"""Road-side infrastructure as anchors: street lights in rows along a road, and traffic lights.

Thesis Sec. 5.1.3.2: street lights, traffic lights and signs are the fixed LEDs (anchors) of a
vehicular VLP network. A street light stands ``setback_m`` beside the road edge at ``height_m``;
its lamp faces down, tilted by ``tilt_rad`` towards the road centre line, so its normal is
(0, -+sin tilt, -cos tilt) for the lights on the left (+y) and right (-y) sides. Rows run along the
world x axis from x = 0 with the given spacing; the right-hand row is shifted by ``stagger_m``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from channel.network import unit_vectors

__all__ = ["Anchors", "street_lights", "join_anchors"]


@dataclass(frozen=True, eq=False)
class Anchors:
    """Fixed LEDs: ids (anchors,), position (anchors, 3) m, normal (anchors, 3), power_w (anchors,)
    W, order (anchors,) Lambertian order, fov_rad (anchors,) FOV half-angle."""

    ids: tuple[str, ...]
    position: np.ndarray
    normal: np.ndarray
    power_w: np.ndarray
    order: np.ndarray
    fov_rad: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, float).reshape(-1, 3))
        object.__setattr__(self, "normal", unit_vectors(np.asarray(self.normal, float).reshape(-1, 3)))
        for name in ("power_w", "order", "fov_rad"):
            object.__setattr__(self, name, np.broadcast_to(np.asarray(getattr(self, name), float), (len(self.ids),)))

    def __len__(self) -> int:
        return len(self.ids)


def street_lights(
    *, length_m: float, spacing_m: float, height_m: float, road_half_width_m: float, setback_m: float = 1.0,
    tilt_rad: float = 0.0, power_w: float, order: float, fov_rad: float, sides: str = "both", stagger_m: float = 0.0,
    x0_m: float = 0.0,
) -> Anchors:
    """Rows of street lights along x in [x0, x0 + length] at y = +-(road_half_width + setback)."""
    if spacing_m <= 0 or length_m < 0:
        raise ValueError("street lights need spacing_m > 0 and length_m >= 0")
    xs = x0_m + np.arange(0.0, length_m + 1e-9, spacing_m)
    rows = {"both": (1, -1), "left": (1,), "right": (-1,)}[sides]
    pos, nrm, ids = [], [], []
    for side in rows:
        x = xs + (stagger_m if side < 0 else 0.0)
        x = x[x <= x0_m + length_m + 1e-9]
        y = side * (road_half_width_m + setback_m)
        pos.append(np.column_stack([x, np.full_like(x, y), np.full_like(x, height_m)]))
        # tilted towards the road centre: the normal leans to -y on the left row, +y on the right
        nrm.append(np.tile([0.0, -side * np.sin(tilt_rad), -np.cos(tilt_rad)], (len(x), 1)))
        ids += [f"S{'L' if side > 0 else 'R'}{k}" for k in range(len(x))]
    return Anchors(tuple(ids), np.concatenate(pos), np.concatenate(nrm), power_w, order, fov_rad)


def join_anchors(*groups: Anchors) -> Anchors:
    """One anchor table from several (street lights, traffic lights), in the given order."""
    return Anchors(
        tuple(i for g in groups for i in g.ids),
        np.concatenate([g.position for g in groups]), np.concatenate([g.normal for g in groups]),
        np.concatenate([g.power_w for g in groups]), np.concatenate([g.order for g in groups]),
        np.concatenate([g.fov_rad for g in groups]),
    )
