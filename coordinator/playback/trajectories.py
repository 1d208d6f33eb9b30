"""Vehicle trajectories over time and the built-in generators.

``Trajectories`` holds, per epoch and vehicle, the box centre (x, y) in m, the heading (yaw, rad
from world +x, counter-clockwise) and the speed (m/s); NaN marks a vehicle that is not on the road
at that epoch (not yet entered, or left), so vehicles appear and disappear during a trace.

Generators (all deterministic for a given ``numpy.random.Generator``):
- ``highway``: a straight multi-lane road along +x; vehicles enter at x = 0 at staggered times
  and leave at the end; each changes lane now and then with a smooth cosine lateral profile.
- ``platoon``: vehicles in one lane at a fixed gap and a common speed profile.
- ``intersection``: two crossing roads with a traffic signal; vehicles queue at the red light.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Trajectories", "highway", "platoon", "intersection"]


@dataclass(frozen=True, eq=False)
class Trajectories:
    """times_s (epochs,); centre_xy (epochs, vehicles, 2) m; yaw_rad, speed_mps (epochs, vehicles)."""

    times_s: np.ndarray
    vehicle_ids: tuple[str, ...]
    vehicle_types: tuple[str, ...]
    centre_xy: np.ndarray
    yaw_rad: np.ndarray
    speed_mps: np.ndarray

    @property
    def present(self) -> np.ndarray:
        """(epochs, vehicles) bool: the vehicle is on the road."""
        return np.all(np.isfinite(self.centre_xy), axis=-1)

    @property
    def n_epochs(self) -> int:
        return len(self.times_s)

    def take_epochs(self, n: int) -> "Trajectories":
        """The first n epochs (vehicles never present in them are kept, with NaN rows)."""
        return Trajectories(self.times_s[:n], self.vehicle_ids, self.vehicle_types, self.centre_xy[:n],
                            self.yaw_rad[:n], self.speed_mps[:n])


def _epochs(duration_s: float, rate_hz: float) -> np.ndarray:
    return np.arange(int(round(duration_s * rate_hz)) + 1) / rate_hz


def _lane_offsets(t: np.ndarray, lanes: int, first: int, rng: np.random.Generator, change_rate_hz: float,
                  change_s: float) -> np.ndarray:
    """(epochs,) lane index over time (float during a change) with Poisson-timed changes."""
    lane = np.full(t.shape, float(first))
    start = rng.exponential(1.0 / change_rate_hz) if change_rate_hz > 0 else np.inf
    while start < t[-1]:
        current = lane[np.searchsorted(t, start)]
        target = current + rng.choice([-1.0, 1.0]) if 0 < current < lanes - 1 else (1.0 if current == 0 else current - 1.0)
        target = float(np.clip(target, 0, lanes - 1))
        s = np.clip((t - start) / change_s, 0.0, 1.0)
        lane = np.where(t >= start, current + (target - current) * (1 - np.cos(np.pi * s)) / 2, lane)
        start += change_s + rng.exponential(1.0 / change_rate_hz)
    return lane


def highway(
    *, vehicles: int, lanes: int, lane_width_m: float, length_m: float, duration_s: float, rate_hz: float,
    speed_mps: float, speed_spread_mps: float, lane_change_rate_hz: float, lane_change_s: float = 4.0,
    entry_window_s: float = 0.0, spread_m: float = 400.0, min_gap_m: float = 10.0,
    rng: np.random.Generator, vehicle_type: str = "car",
) -> Trajectories:
    """A straight road along +x with lane centres at y = (i - (lanes-1)/2) lane_width.

    Vehicles start in lanes round-robin, at least ``min_gap_m`` apart within a lane, spread over
    [0, spread_m] (or, with ``entry_window_s`` > 0, all enter at x = 0 at staggered times); lane i
    drives at speed_mps + (i - (lanes-1)/2) * speed_spread_mps. A vehicle leaves when x > length_m.
    Lane changes keep the vehicle's speed, so it may close in on the traffic of its new lane.
    """
    t = _epochs(duration_s, rate_hz)
    n = vehicles
    first_lane = np.arange(n) % lanes
    per_lane = np.bincount(first_lane, minlength=lanes)
    if entry_window_s > 0:
        entry = np.sort(rng.uniform(0, entry_window_s, n))
        x0 = np.zeros(n)
    else:
        entry = np.zeros(n)
        x0 = np.zeros(n)
        for lane in range(lanes):  # setup: random gaps of at least min_gap_m within each lane
            m = per_lane[lane]
            slack = max(spread_m - m * min_gap_m, 0.0)
            x0[first_lane == lane] = np.sort(rng.uniform(0, slack, m))[::-1] + min_gap_m * np.arange(m)[::-1]
    speed = speed_mps + (first_lane - (lanes - 1) / 2.0) * speed_spread_mps
    centre = np.full((len(t), n, 2), np.nan)
    yaw = np.full((len(t), n), np.nan)
    spd = np.full((len(t), n), np.nan)
    for k in range(n):  # setup, not a hot path
        lane = _lane_offsets(t, lanes, first_lane[k], rng, lane_change_rate_hz, lane_change_s)
        y = (lane - (lanes - 1) / 2.0) * lane_width_m
        x = x0[k] + speed[k] * (t - entry[k])
        vy = np.gradient(y, t)
        on = (t >= entry[k]) & (x <= length_m)
        centre[on, k] = np.column_stack([x, y])[on]
        yaw[on, k] = np.arctan2(vy, speed[k])[on]  # heading follows the velocity
        spd[on, k] = np.hypot(speed[k], vy)[on]
    return Trajectories(t, tuple(f"veh{k}" for k in range(n)), (vehicle_type,) * n, centre, yaw, spd)


def platoon(
    *, vehicles: int, gap_m: float, duration_s: float, rate_hz: float, speed_mps: float,
    speed_amplitude_mps: float = 0.0, speed_period_s: float = 20.0, lane_y_m: float = 0.0,
    vehicle_length_m: float = 4.5, vehicle_type: str = "car",
) -> Trajectories:
    """A one-lane platoon along +x with a common (sinusoidal) speed and a constant gap."""
    t = _epochs(duration_s, rate_hz)
    v = speed_mps + speed_amplitude_mps * np.sin(2 * np.pi * t / speed_period_s)
    lead = np.concatenate([[0.0], np.cumsum(np.diff(t) * (v[1:] + v[:-1]) / 2)])  # trapezoid rule
    offsets = -np.arange(vehicles) * (gap_m + vehicle_length_m) + (vehicles - 1) * (gap_m + vehicle_length_m)
    x = lead[:, None] + offsets[None, :]
    centre = np.stack([x, np.full_like(x, lane_y_m)], axis=-1)
    ids = tuple(f"p{k}" for k in range(vehicles))
    return Trajectories(t, ids, (vehicle_type,) * vehicles, centre, np.zeros_like(x),
                        np.repeat(v[:, None], vehicles, axis=1))


def intersection(
    *, vehicles_per_approach: int, duration_s: float, rate_hz: float, speed_mps: float, arm_m: float,
    green_s: float, headway_s: float, lane_offset_m: float = 1.75, vehicle_length_m: float = 4.5,
    vehicle_type: str = "car",
) -> Trajectories:
    """Two roads crossing at the origin; eastbound traffic (along +x) has green first, then
    northbound (along +y). Vehicles arrive every ``headway_s``, stop at the stop line (arm end
    minus 2 m) behind the queue while red, and leave ``arm_m`` past the centre."""
    t = _epochs(duration_s, rate_hz)
    dt = 1.0 / rate_hz
    n = 2 * vehicles_per_approach
    centre = np.full((len(t), n, 2), np.nan)
    yaw = np.full((len(t), n), np.nan)
    spd = np.full((len(t), n), np.nan)
    stop_s = arm_m - 2.0 - vehicle_length_m / 2  # path position of the stop line (front bumper)
    for a in range(2):  # approach 0: eastbound, green in even phases; 1: northbound
        s = np.full(vehicles_per_approach, -np.inf)
        for i, time in enumerate(t):  # a queue is a sequential process, setup only
            green = int(time // green_s) % 2 == a
            arrived = time >= np.arange(vehicles_per_approach) * headway_s
            s = np.where(arrived & ~np.isfinite(s), 0.0, s)
            limit = np.full(vehicles_per_approach, np.inf)
            ahead = np.concatenate([[np.inf], s[:-1]])
            limit = np.minimum(limit, ahead - vehicle_length_m - 2.0)  # keep a 2 m gap to the one ahead
            if not green:
                limit = np.where(s <= stop_s, np.minimum(limit, stop_s), limit)
            with np.errstate(invalid="ignore"):  # not-yet-arrived vehicles sit at -inf
                step = np.where(np.isfinite(s), np.clip(limit - s, 0.0, speed_mps * dt), 0.0)
            on = np.isfinite(s) & (s <= 2 * arm_m)
            cols = a * vehicles_per_approach + np.arange(vehicles_per_approach)
            along, across = s - arm_m, -lane_offset_m if a == 0 else lane_offset_m
            xy = np.column_stack([along, np.full_like(s, across)]) if a == 0 else np.column_stack([np.full_like(s, across), along])
            centre[i, cols[on]] = xy[on]
            yaw[i, cols[on]] = 0.0 if a == 0 else np.pi / 2
            spd[i, cols[on]] = step[on] / dt
            s = np.where(np.isfinite(s), s + step, s)
    ids = tuple(f"{'e' if k < vehicles_per_approach else 'n'}{k % vehicles_per_approach}" for k in range(n))
    return Trajectories(t, ids, (vehicle_type,) * n, centre, yaw, spd)
