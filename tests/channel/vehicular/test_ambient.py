import numpy as np
import pytest

from channel.vehicular.ambient import outdoor_noise
from channel.noise import ShotThermalNoise


def test_outdoor_noise_at_night_is_the_base_model():
    base = ShotThermalNoise()
    assert outdoor_noise(base, 0.0) == base


def test_outdoor_noise_adds_ambient_photocurrent():
    base = ShotThermalNoise()
    day = outdoor_noise(base, 50.0)
    expected = base.background_current_a + base.responsivity_a_per_w * 50.0 * base.area_m2  # I_bg = R_p E A
    assert day.background_current_a == pytest.approx(expected, rel=1e-12)
    alpha = np.array([1e-7, 1e-6])
    # the background variance term grows linearly with I_bg: check it against the model's own terms
    delta = day.current_variance_a2(alpha) - base.current_variance_a2(alpha)
    q = 1.602176634e-19
    np.testing.assert_allclose(delta, 2 * q * (expected - base.background_current_a) * base.i2 * base.bandwidth_hz,
                               rtol=1e-9)
    assert np.all(day.sigma_w(alpha) > base.sigma_w(alpha))


def test_outdoor_noise_rejects_negative_or_nan_irradiance():
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="ambient_irradiance_w_m2"):
            outdoor_noise(ShotThermalNoise(), bad)
