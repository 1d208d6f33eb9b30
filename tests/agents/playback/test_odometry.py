import numpy as np

from agents.playback.odometry import dead_reckon, odometry_from_motion


def test_dead_reckon_matches_closed_form():
    x = np.array([[1.0, 2.0], [0.0, 0.0]])
    out = dead_reckon(x, np.array([10.0, 4.0]), np.array([0.0, np.pi / 2]), 0.1)
    np.testing.assert_allclose(out, [[2.0, 2.0], [0.0, 0.4]], atol=1e-12)


def test_noiseless_odometry_reproduces_the_true_displacement(rng):
    prev, cur = rng.uniform(-50, 50, (20, 2)), rng.uniform(-50, 50, (20, 2))
    v, h = odometry_from_motion(prev, cur, 0.1, rng, speed_sigma_mps=0.0, heading_sigma_rad=0.0)
    np.testing.assert_allclose(dead_reckon(prev, v, h, 0.1), cur, atol=1e-9)


def test_odometry_noise_has_the_configured_std(rng):
    prev, cur = np.zeros((20000, 2)), np.tile([2.0, 0.0], (20000, 1))
    v, h = odometry_from_motion(prev, cur, 0.1, rng, speed_sigma_mps=0.3, heading_sigma_rad=0.01)
    assert abs(np.mean(v) - 20.0) < 0.02 and abs(np.std(v) - 0.3) < 0.01
    assert abs(np.std(h) - 0.01) < 5e-4
