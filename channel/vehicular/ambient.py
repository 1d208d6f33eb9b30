"""Outdoor receiver noise: ambient light (sky, sun, other lamps) raises the background shot term.

In the Komine-Nakagawa model (Keskin 2018, Sec. 5.5; ``channel.noise.ShotThermalNoise``) the background shot
noise is 2 q I_bg I_2 B with I_bg the DC photocurrent of the ambient light. Outdoors the ambient
optical power on a PD of area A under irradiance E (W/m^2, after the optical filter) is E A, so

    I_bg = R_p E A                                                (photocurrent of ambient light)

added to the indoor background of the base model. Night-time (E = 0) leaves the base model as is.
"""

from __future__ import annotations

from dataclasses import replace

from channel.noise import ShotThermalNoise

__all__ = ["outdoor_noise"]


def outdoor_noise(base: ShotThermalNoise, ambient_irradiance_w_m2: float) -> ShotThermalNoise:
    """``base`` with its background current raised by the ambient light R_p E A (A: the model's area)."""
    if not ambient_irradiance_w_m2 >= 0.0:
        raise ValueError(f"ambient_irradiance_w_m2 must be >= 0, got {ambient_irradiance_w_m2}")
    ambient_a = base.responsivity_a_per_w * ambient_irradiance_w_m2 * base.area_m2  # I_bg = R_p E A
    return replace(base, background_current_a=base.background_current_a + ambient_a)
