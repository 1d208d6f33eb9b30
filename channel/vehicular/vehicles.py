"""Vehicles as VLC units: a body frame with a heading, a box, lamps as LEDs and PDs (thesis 5.1.3.2).

Body frame: origin at the centre of the box footprint on the road (z = 0), x forward, y left,
z up. A vehicle at centre (x, y) with heading psi (radians from world +x, counter-clockwise) has
its mount at body offset o at world point [x, y, 0] + R_z(psi) o, normals rotated alike. The
heading is known to the vehicle (the thesis assumes known orientations), so the offsets a_{j,k}
and b_{j,l} of eqs. 5.5-5.6 are the rotated body offsets of the current epoch.

``standard_vehicle`` puts two headlights at the front corners (normals along the heading), two
taillights at the rear corners (normals against it), and three PDs: front (facing forward, hears
the taillights ahead), rear (facing back, hears the headlights behind) and roof (facing up,
hears street lights). ``Fleet`` flattens the mounts of every vehicle of a trace into the emitter
and PD tables of a ``channel.network.Network``: anchors first, then each vehicle's LEDs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from channel.network import Network, unit_vectors
from channel.vehicular.road import Anchors

__all__ = ["Mount", "VehicleType", "standard_vehicle", "Fleet"]


@dataclass(frozen=True)
class Mount:
    """An LED (strength = power_w) or a PD (strength = area_m2) at a body-frame offset (m)."""

    id: str
    offset: tuple[float, float, float]
    normal: tuple[float, float, float]
    strength: float
    fov_rad: float
    order: float = 1.0  # Lambertian order (LEDs only)


@dataclass(frozen=True)
class VehicleType:
    """A vehicle model: box dimensions (m), its LEDs and PDs in the body frame."""

    name: str
    length_m: float
    width_m: float
    height_m: float
    leds: tuple[Mount, ...]
    pds: tuple[Mount, ...]


def standard_vehicle(
    name: str, *, length_m: float, width_m: float, height_m: float, lamp_height_m: float,
    headlight_power_w: float, headlight_order: float, headlight_fov_rad: float,
    taillight_power_w: float, taillight_order: float, taillight_fov_rad: float,
    pd_area_m2: float, pd_fov_rad: float, roof_pd_fov_rad: float, pd_height_m: float | None = None,
) -> VehicleType:
    """Headlights and taillights at the box corners (inset 0.2 m), PDs front, rear and roof."""
    fx, ly = length_m / 2.0, width_m / 2.0 - 0.2
    pd_z = lamp_height_m if pd_height_m is None else pd_height_m
    leds = (
        Mount("head_l", (fx, ly, lamp_height_m), (1.0, 0.0, 0.0), headlight_power_w, headlight_fov_rad, headlight_order),
        Mount("head_r", (fx, -ly, lamp_height_m), (1.0, 0.0, 0.0), headlight_power_w, headlight_fov_rad, headlight_order),
        Mount("tail_l", (-fx, ly, lamp_height_m), (-1.0, 0.0, 0.0), taillight_power_w, taillight_fov_rad, taillight_order),
        Mount("tail_r", (-fx, -ly, lamp_height_m), (-1.0, 0.0, 0.0), taillight_power_w, taillight_fov_rad, taillight_order),
    )
    pds = (
        Mount("front", (fx, 0.0, pd_z), (1.0, 0.0, 0.0), pd_area_m2, pd_fov_rad),
        Mount("rear", (-fx, 0.0, pd_z), (-1.0, 0.0, 0.0), pd_area_m2, pd_fov_rad),
        Mount("roof", (0.0, 0.0, height_m), (0.0, 0.0, 1.0), pd_area_m2, roof_pd_fov_rad),
    )
    return VehicleType(name, length_m, width_m, height_m, leds, pds)


def _rotate(yaw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 3): body vectors v (n, 3) turned by yaw (n,) about z (R_z(psi) o)."""
    if len(v) == 0:
        return v
    return Rotation.from_euler("z", yaw[:, None]).apply(v)


@dataclass(frozen=True, eq=False)
class Fleet:
    """All vehicles of a trace with their hardware, flattened, plus the anchors.

    pd_unit (pds,), pd_body (pds, 3), pd_normal_body (pds, 3), pd_area_m2, pd_fov_rad, pd_ids;
    led_unit (leds,), led_body, led_normal_body, led_power_w, led_order, led_fov_rad, led_ids;
    half_size (vehicles, 3) m, box half lengths along the body axes.
    """

    vehicle_ids: tuple[str, ...]
    types: tuple[VehicleType, ...]
    anchors: Anchors

    def __post_init__(self) -> None:
        pd = [(j, m) for j, t in enumerate(self.types) for m in t.pds]
        led = [(j, m) for j, t in enumerate(self.types) for m in t.leds]

        def table(rows, getter, shape=()):
            return np.array([getter(m) for _, m in rows], float).reshape(len(rows), *shape)

        sets = {
            "pd_unit": np.array([j for j, _ in pd], np.intp), "pd_body": table(pd, lambda m: m.offset, (3,)),
            "pd_normal_body": unit_vectors(table(pd, lambda m: m.normal, (3,))),
            "pd_area_m2": table(pd, lambda m: m.strength), "pd_fov_rad": table(pd, lambda m: m.fov_rad),
            "pd_ids": tuple(m.id for _, m in pd),
            "led_unit": np.array([j for j, _ in led], np.intp), "led_body": table(led, lambda m: m.offset, (3,)),
            "led_normal_body": unit_vectors(table(led, lambda m: m.normal, (3,))),
            "led_power_w": table(led, lambda m: m.strength), "led_order": table(led, lambda m: m.order),
            "led_fov_rad": table(led, lambda m: m.fov_rad),
            "led_ids": tuple(f"{self.vehicle_ids[j]}.{m.id}" for j, m in led),
            "half_size": np.array([[t.length_m, t.width_m, t.height_m] for t in self.types], float).reshape(-1, 3) / 2.0,
        }
        for name, value in sets.items():
            object.__setattr__(self, name, value)

    @property
    def n_vehicles(self) -> int:
        return len(self.vehicle_ids)

    @property
    def n_anchors(self) -> int:
        return len(self.anchors)

    @property
    def emitter_unit(self) -> np.ndarray:
        """(emitters,) -1 for anchors, then the carrying vehicle of each LED."""
        return np.concatenate([np.full(self.n_anchors, -1, np.intp), self.led_unit])

    @property
    def emitter_fov_rad(self) -> np.ndarray:
        return np.concatenate([self.anchors.fov_rad, self.led_fov_rad])

    def positions(self, centre_xy: np.ndarray) -> np.ndarray:
        """(vehicles, 3) m unit positions [x, y, 0] (absent vehicles: NaN stays NaN)."""
        return np.column_stack([centre_xy, np.zeros(len(centre_xy))])

    def network(self, yaw_rad: np.ndarray, link_pd: np.ndarray, link_emitter: np.ndarray) -> Network:
        """The epoch's network: body offsets turned by each vehicle's heading (vehicles,) rad."""
        yaw = np.nan_to_num(np.asarray(yaw_rad, float))
        a = self.anchors
        return Network(
            unit_ids=self.vehicle_ids,
            emitter_ids=a.ids + self.led_ids,
            emitter_unit=self.emitter_unit,
            emitter_offset=np.concatenate([a.position, _rotate(yaw[self.led_unit], self.led_body)]),
            emitter_normal=np.concatenate([a.normal, _rotate(yaw[self.led_unit], self.led_normal_body)]),
            emitter_power_w=np.concatenate([a.power_w, self.led_power_w]),
            emitter_order=np.concatenate([a.order, self.led_order]),
            pd_unit=self.pd_unit,
            pd_offset=_rotate(yaw[self.pd_unit], self.pd_body),
            pd_normal=_rotate(yaw[self.pd_unit], self.pd_normal_body),
            pd_area_m2=self.pd_area_m2,
            link_pd=np.asarray(link_pd, np.intp),
            link_emitter=np.asarray(link_emitter, np.intp),
            pd_ids=self.pd_ids,
        )
