"""Synthetic scenarios for scaling runs: a grid of ceiling LEDs and N units placed at random.

Every unit carries an upward PD that hears its ``anchors_heard`` nearest ceiling LEDs, a downward
PD that hears the LED of each of its ``k`` nearest units, and one upward LED, so unit j's
cooperative links run from unit i's LED (below) to unit j's downward PD (above) and face both ways.
The result is a plain dict in the scenario format (``coordinator.scenario.schema``), written as TOML by
``to_toml``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["grid_scenario", "to_toml"]

UNIT_HEIGHT_M = 1.0
PD_UP_M = 0.25  # the downward PD sits this far above the unit centre, the LED as far below


def grid_scenario(units: int, *, k: int = 4, anchor_spacing_m: float = 5.0, room_height_m: float = 4.0,
                  anchors_heard: int = 4, seed: int = 1, schedule: str = "synchronous",
                  max_iterations: int = 1000) -> dict[str, Any]:
    """A scenario dict with ``units`` units; the room side grows as sqrt(units) (about 4 m^2 per unit)."""
    if units < 2:
        raise ValueError(f"--units must be >= 2, got {units}")
    if not 1 <= k < units:
        raise ValueError(f"--k must be in [1, units - 1], got {k}")
    side = max(10.0, math.ceil(2.0 * math.sqrt(units)))
    n_grid = max(2, round(side / anchor_spacing_m))
    coords = (np.arange(n_grid) + 0.5) * side / n_grid
    anchors_xy = np.array([(x, y) for y in coords for x in coords])
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.5, side - 0.5, size=(units, 2))
    anchors = [{"id": f"L{a + 1}", "position": [float(x), float(y), room_height_m], "normal": [0.0, 0.0, -1.0],
                "power_w": 1.0, "lambertian_order": 1} for a, (x, y) in enumerate(anchors_xy)]
    d_anchor = np.linalg.norm(xy[:, None] - anchors_xy[None], axis=-1)
    d_unit = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    np.fill_diagonal(d_unit, np.inf)
    out_units = []
    for j in range(units):
        ceiling = np.argsort(d_anchor[j], kind="stable")[: min(anchors_heard, len(anchors))]
        near = np.argsort(d_unit[j], kind="stable")[:k]
        out_units.append({
            "id": f"V{j + 1}",
            "position": [float(xy[j, 0]), float(xy[j, 1]), UNIT_HEIGHT_M],
            "pds": [
                {"id": "up", "offset": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0], "area_m2": 1e-4,
                 "hears": [f"L{a + 1}" for a in sorted(ceiling)]},
                {"id": "down", "offset": [0.0, 0.0, PD_UP_M], "normal": [0.0, 0.0, -1.0], "area_m2": 1e-4,
                 "hears": [f"V{i + 1}.led1" for i in sorted(near)]},
            ],
            "leds": [{"id": "led1", "offset": [0.0, 0.0, -PD_UP_M], "normal": [0.0, 0.0, 1.0], "power_w": 1.0,
                      "lambertian_order": 1}],
        })
    return {
        "scenario": {"name": f"grid-{units}-k{k}", "seed": int(seed), "dimension": 2,
                     "room": [side, side, room_height_m]},
        "algorithm": {"name": "csgp", "schedule": schedule, "max_iterations": int(max_iterations)},
        "anchors": anchors,
        "units": out_units,
    }


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(_value(x) for x in v) + "]"


def _table(lines: list[str], header: str, table: dict[str, Any]) -> None:
    lines.append(header)
    lines += [f"{key} = {_value(v)}" for key, v in table.items() if not (isinstance(v, list) and v and isinstance(v[0], dict))]
    lines.append("")


def to_toml(scenario: dict[str, Any], comment: str = "") -> str:
    """TOML text of a scenario dict of the shape ``grid_scenario`` returns."""
    lines = [f"# {line}" for line in comment.splitlines()] + ([""] if comment else [])
    for section in ("scenario", "algorithm", "noise", "comms"):
        if section in scenario:
            _table(lines, f"[{section}]", scenario[section])
    for anchor in scenario["anchors"]:
        _table(lines, "[[anchors]]", anchor)
    for unit in scenario["units"]:
        _table(lines, "[[units]]", unit)
        for pd in unit["pds"]:
            _table(lines, "  [[units.pds]]", pd)
        for led in unit.get("leds", []):
            _table(lines, "  [[units.leds]]", led)
    return "\n".join(lines)
