"""The channel ``Network`` of a validated scenario spec, built in one place for the checks and the ``Scenario``.

Emitters are the anchors in file order, then every unit's LEDs ("V2.led1"); PDs follow the units
in order. Offsets and normals are turned into the world frame with each unit's true orientation.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from channel.network import Network
from coordinator.scenario.schema import PdSpec, ScenarioSpec

__all__ = ["Emitter", "emitters", "world_pds", "spec_network", "true_positions"]


@dataclasses.dataclass(frozen=True)
class Emitter:
    """One transmitter of a scenario: an anchor (``unit == -1``, offset = world position) or a unit LED."""

    id: str
    unit: int
    offset: list[float]
    normal: list[float]
    power_w: float
    order: float
    fov_deg: float


def emitters(spec: ScenarioSpec) -> list[Emitter]:
    """Anchors in file order, then every unit's LEDs ("V2.led1")."""
    out = [Emitter(a.id, -1, a.position, a.normal, a.power_w, a.lambertian_order, a.fov_deg) for a in spec.anchors]
    for j, u in enumerate(spec.units):
        out += [
            Emitter(f"{u.id}.{led.id}", j, u.to_world(led.offset), u.to_world(led.normal), led.power_w,
                    led.lambertian_order, led.fov_deg)
            for led in u.leds
        ]
    return out


def world_pds(spec: ScenarioSpec) -> list[tuple[int, str, PdSpec]]:
    """(unit index, PD id, PD) for every PD, units in order; offsets and normals in the world frame."""
    return [
        (j, pid, pd.model_copy(update={"offset": u.to_world(pd.offset), "normal": u.to_world(pd.normal)}))
        for j, u in enumerate(spec.units)
        for pid, pd in zip(u.pd_ids(), u.pds)
    ]


def spec_network(spec: ScenarioSpec, links: list[tuple[int, int]]) -> Network:
    """The hardware of ``spec`` with the given (pd index, emitter index) links."""
    em, pds = emitters(spec), world_pds(spec)
    return Network(
        unit_ids=tuple(u.id for u in spec.units),
        emitter_ids=tuple(e.id for e in em),
        emitter_unit=np.array([e.unit for e in em]),
        emitter_offset=np.array([e.offset for e in em]),
        emitter_normal=np.array([e.normal for e in em]),
        emitter_power_w=np.array([e.power_w for e in em]),
        emitter_order=np.array([e.order for e in em]),
        pd_unit=np.array([j for j, _, _ in pds]),
        pd_offset=np.array([pd.offset for _, _, pd in pds]),
        pd_normal=np.array([pd.normal for _, _, pd in pds]),
        pd_area_m2=np.array([pd.area_m2 for _, _, pd in pds]),
        link_pd=np.array([p for p, _ in links], dtype=np.intp),
        link_emitter=np.array([e for _, e in links], dtype=np.intp),
        pd_ids=tuple(pid for _, pid, _ in pds),
    )


def true_positions(spec: ScenarioSpec) -> np.ndarray:
    """(units, 3) m true unit positions."""
    return np.array([u.position for u in spec.units], dtype=float)
