"""Dead reckoning from a vehicle's own odometry: the prediction step of the playback tracker.

Over one epoch of length dt the vehicle measures its travelled speed v and heading psi (wheel
odometry and a compass/IMU) and predicts its planar position from the previous estimate,

    x_k^- = x_{k-1} + v dt [cos psi, sin psi]            (unicycle model, constant over the epoch)

[choice] This is the motion model of Thrun et al., Probabilistic Robotics (2005) Sec. 5.4 with
the rotation folded into one heading per epoch; the thesis (Sec. 5.1.3.2) gives no motion model.
The odometry noise is additive Gaussian on v (m/s) and psi (rad).
"""

from __future__ import annotations

import numpy as np

__all__ = ["dead_reckon", "odometry_from_motion"]


def dead_reckon(x: np.ndarray, speed_mps: np.ndarray, heading_rad: np.ndarray, dt_s: float) -> np.ndarray:
    """(..., 2) m predicted positions x + v dt [cos psi, sin psi] for x (..., 2), v and psi (...)."""
    step = np.asarray(speed_mps, float) * dt_s
    return x + step[..., None] * np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=-1)


def odometry_from_motion(
    previous_xy: np.ndarray, current_xy: np.ndarray, dt_s: float, rng: np.random.Generator, *,
    speed_sigma_mps: float, heading_sigma_rad: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Noisy (speed (...), heading (...)) a vehicle measures for its true motion between epochs.

    previous_xy, current_xy : (..., 2) m true centres; the noiseless odometry reproduces the true
    displacement exactly through ``dead_reckon``.
    """
    d = np.asarray(current_xy, float) - np.asarray(previous_xy, float)
    speed = np.hypot(d[..., 0], d[..., 1]) / dt_s
    heading = np.arctan2(d[..., 1], d[..., 0])
    noise = rng.standard_normal((2, *speed.shape))
    return speed + speed_sigma_mps * noise[0], heading + heading_sigma_rad * noise[1]
