"""Noise models: moments against theory over many seeded draws, and the per-link stream property."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from channel.lambertian import los_gain
from channel.links import link_gains
from channel.measurements import draw_measurements
from channel.network import Network
from channel.noise import (
    ELEMENTARY_CHARGE_C,
    GaussianNoise,
    MismatchNoise,
    OutlierNoise,
    ShotThermalNoise,
    link_streams,
)

TRIALS = 40_000
SIGMA = 1.336e-8


def _streams(links: int, seed: int = 7) -> list[np.random.Generator]:
    return link_streams(seed, 0, np.arange(links), np.zeros(links, int))


def _draw(model, alpha_row: np.ndarray, trials: int = TRIALS, seed: int = 7) -> np.ndarray:
    alpha = np.broadcast_to(alpha_row, (trials, alpha_row.size)).copy()
    return model.sample(alpha, _streams(alpha_row.size, seed))


def _assert_moments(noise: np.ndarray, mean: float, var: float, *, n_sigma: float = 5.0) -> None:
    """Sample mean and variance of every column within n_sigma standard errors of theory
    (the variance's standard error from the sample fourth moment)."""
    n = noise.shape[0]
    m = noise.mean(axis=0)
    v = noise.var(axis=0, ddof=1)
    m4 = np.mean((noise - m) ** 4, axis=0)
    assert np.all(np.abs(m - mean) <= n_sigma * np.sqrt(var / n)), (m, mean)
    assert np.all(np.abs(v - var) <= n_sigma * np.sqrt((m4 - v**2) / n)), (v, var)


# --- shot-thermal -----------------------------------------------------------------------------


def test_shot_thermal_default_matches_calibrated_sigma():
    """Thesis Sec. 5.5: at the calibrated bandwidth the noise equals the thesis's sigma = 1.336e-8 W, the
    signal shot term is < 0.1% of it even at 10 W ceiling power (P_r <= 5 uW), and the thermal
    terms are < 1e-4 of the background shot term."""
    model = ShotThermalNoise()
    assert_allclose(model.sigma_w(np.array([0.0])), SIGMA, rtol=2e-3)
    assert model.sigma_w(np.array([5e-6]))[0] / model.sigma_w(np.array([0.0]))[0] - 1 < 1e-3
    no_thermal = 2 * ELEMENTARY_CHARGE_C * model.background_current_a * model.i2 * model.bandwidth_hz
    assert model.current_variance_a2(np.array(0.0)) / no_thermal - 1 < 1e-4


def test_shot_thermal_komine_bandwidth_gives_a_sigma_of_0_68_microwatt():
    """Komine's B = 100 MHz gives sigma_P = sigma_I / R_p = 6.8e-7 W."""
    assert_allclose(ShotThermalNoise(bandwidth_hz=100e6).sigma_w(np.array([0.0])), 6.8e-7, rtol=1e-2)


def test_shot_thermal_variance_grows_linearly_with_signal():
    """The signal shot term 2 q R_p P_r B, referred to the optical input (/R_p^2)."""
    model = ShotThermalNoise(bandwidth_hz=1e6)
    p = np.array([0.0, 1e-3, 1e-2])
    var = model.sigma_w(p) ** 2
    slope = 2 * ELEMENTARY_CHARGE_C * model.bandwidth_hz / model.responsivity_a_per_w
    assert_allclose(var - var[0], slope * p, rtol=1e-12)


def test_shot_thermal_moments_match_theory_per_link():
    model = ShotThermalNoise(bandwidth_hz=1e6)
    alpha = np.array([1e-7, 1e-3, 1e-1])  # background-dominated up to shot-dominated links
    noise = _draw(model, alpha) - alpha
    for k, a in enumerate(alpha):
        _assert_moments(noise[:, k: k + 1], 0.0, float(model.sigma_w(np.array([a]))[0] ** 2))
    assert noise[:, 2].std() > 3 * noise[:, 0].std()  # the signal-dependent term is visible


# --- outliers ---------------------------------------------------------------------------------


@pytest.mark.parametrize("bias", ["exponential", "uniform", "constant"])
def test_outliers_moments_match_theory(bias):
    model = OutlierNoise(SIGMA, fraction=0.2, bias_w=5e-8, bias=bias)
    alpha = np.full(4, 3e-7)
    noise = _draw(model, alpha) - alpha
    mean, var = model.moments()
    _assert_moments(noise, mean, var)
    second = {"exponential": 2.0, "uniform": 4.0 / 3.0, "constant": 1.0}[bias]
    assert_allclose(var, SIGMA**2 + 0.2 * second * 5e-8**2 - (0.2 * 5e-8) ** 2, rtol=1e-12)


def test_outliers_bias_hits_the_given_fraction_of_links():
    model = OutlierNoise(SIGMA, fraction=0.3, bias_w=1e-6, bias="constant")
    alpha = np.full(3, 1e-6)
    gauss = _draw(GaussianNoise(SIGMA), alpha)
    biased = (_draw(model, alpha) - gauss) > 0.5e-6
    assert_allclose(biased.mean(axis=0), 0.3, atol=5 * np.sqrt(0.3 * 0.7 / TRIALS))


def test_outliers_fraction_zero_reproduces_gaussian_draw_for_draw():
    alpha = np.full(3, 1e-7)
    assert_allclose(_draw(OutlierNoise(SIGMA, fraction=0.0), alpha, 500), _draw(GaussianNoise(SIGMA), alpha, 500),
                    rtol=0, atol=0)


# --- mismatch ---------------------------------------------------------------------------------


def _facing_pair(order: float = 1.0) -> Network:
    """One LED straight above one PD, 2 m apart, facing each other: alpha = (m+1) P A / (2 pi h^2)."""
    return Network(
        unit_ids=("U",), emitter_ids=("L",), emitter_unit=np.array([-1]),
        emitter_offset=np.array([[0.0, 0.0, 3.0]]), emitter_normal=np.array([[0.0, 0.0, -1.0]]),
        emitter_power_w=np.array([2.0]), emitter_order=np.array([order]),
        pd_unit=np.array([0]), pd_offset=np.zeros((1, 3)), pd_normal=np.array([[0.0, 0.0, 1.0]]),
        pd_area_m2=np.array([1e-4]), link_pd=np.array([0]), link_emitter=np.array([0]),
    )


TRUTH = np.array([[0.0, 0.0, 1.0]])


def test_mismatch_fixed_order_matches_closed_form():
    """m = 1 -> 1.5 and P_T 2 W -> 1.8 W: alpha' / alpha = (2.5 / 2) * 0.9 on the LED axis."""
    net = _facing_pair()
    model = MismatchNoise(GaussianNoise(SIGMA), power_fraction=-0.1, order_fraction=0.5, perturbation="fixed")
    nominal = (1 + 1) * 2.0 * 1e-4 / (2 * np.pi * 2.0**2)
    assert_allclose(link_gains(net, TRUTH), [nominal], rtol=1e-12)
    assert_allclose(model.true_gains(net, TRUTH, seed=1, trials=3), nominal * 1.25 * 0.9, rtol=1e-12)


def test_mismatch_random_power_factor_moments():
    """P_T' = P_T (1 + f u), u ~ U(-1, 1): the gain ratio has mean 1 and variance f^2 / 3."""
    f = 0.2
    net = _facing_pair()
    model = MismatchNoise(GaussianNoise(SIGMA), power_fraction=f, order_fraction=0.0)
    ratio = model.true_gains(net, TRUTH, seed=3, trials=TRIALS)[:, 0] / link_gains(net, TRUTH)[0]
    _assert_moments(ratio[:, None] - 1.0, 0.0, f**2 / 3)
    assert ratio.min() >= 1 - f and ratio.max() <= 1 + f


def test_mismatch_random_order_matches_lambertian_law(rng):
    """Off axis, each trial's true gain is eq. 5.6 with that trial's perturbed order."""
    net = _facing_pair()
    truth = np.array([[1.0, 0.5, 1.0]])
    model = MismatchNoise(GaussianNoise(SIGMA), power_fraction=0.0, order_fraction=0.3)
    _, order_f = model.hardware_factors(seed=5, n_emitters=1, trials=200)
    d = truth[0] - net.emitter_offset[0]
    expected = los_gain(d, net.emitter_normal[0], net.pd_normal[0], 1.0 * order_f[:, 0], 2.0, 1e-4)
    assert_allclose(model.true_gains(net, truth, seed=5, trials=200)[:, 0], expected, rtol=1e-12)
    assert np.ptp(expected) > 0


def test_mismatch_keeps_base_noise_streams(repo_root):
    """Measurements with mismatch minus their true gains are the Gaussian model's noise, draw for draw."""
    from coordinator.scenario.model import load_scenario

    sc = load_scenario(repo_root / "scenarios" / "keskin2018.toml")
    net, truth = sc.network(), sc.truth
    model = MismatchNoise(GaussianNoise(SIGMA), power_fraction=0.2, order_fraction=0.2)
    with_mismatch = draw_measurements(net, truth, model, seed=4, trials=50)
    plain = draw_measurements(net, truth, GaussianNoise(SIGMA), seed=4, trials=50)
    true = model.true_gains(net, truth, seed=4, trials=50)
    assert_allclose(with_mismatch - true, plain - link_gains(net, truth), rtol=0, atol=1e-20)
    assert np.abs(true / link_gains(net, truth) - 1).max() > 0.05


# --- the per-link stream property -------------------------------------------------------------


@pytest.mark.parametrize("model", [
    ShotThermalNoise(),
    OutlierNoise(SIGMA, fraction=0.5),
    MismatchNoise(GaussianNoise(SIGMA), power_fraction=0.1, order_fraction=0.1),
], ids=lambda m: m.name)
def test_new_models_trial_t_is_draw_t(model, repo_root):
    """A run with more trials extends a shorter one (each link its own stream, trial t = draw t)."""
    from coordinator.scenario.model import load_scenario

    sc = load_scenario(repo_root / "scenarios" / "keskin2018.toml")
    short = draw_measurements(sc.network(), sc.truth, model, seed=9, trials=20)
    long = draw_measurements(sc.network(), sc.truth, model, seed=9, trials=60)
    assert_allclose(long[:20], short, rtol=0, atol=0)
    other_seed = draw_measurements(sc.network(), sc.truth, model, seed=10, trials=20)
    assert not np.allclose(other_seed, short, rtol=0, atol=0)


# --- Fisher information with a signal-dependent sigma ----------------------------------------


def test_fisher_information_weights_each_link_by_its_own_sigma(repo_root):
    """eq. 5.12: J(sigma) = sum_k J_k / sigma_k^2, J_k the unit-sigma information of link k alone."""
    from channel.fisher import fisher_information
    from coordinator.scenario.model import load_scenario

    sc = load_scenario(repo_root / "scenarios" / "keskin2018.toml")
    net, truth = sc.network(), sc.truth
    sigma = ShotThermalNoise(background_current_a=0.0).sigma_w(link_gains(net, truth))
    assert np.ptp(sigma) / sigma.max() > 0.1  # no ambient light: the shot term sets sigma per link
    parts = [fisher_information(net.subset_links(np.arange(net.n_links) == k), truth, np.ones(1), dim=3)
             for k in range(net.n_links)]
    expected = sum(p / s**2 for p, s in zip(parts, sigma))
    assert_allclose(fisher_information(net, truth, sigma, dim=3), expected, rtol=1e-12)


def test_scenario_bounds_use_shot_thermal_sigma_at_true_alpha(repo_root):
    from channel.fisher import crlb_per_unit
    from coordinator.run.runner import bounds
    from coordinator.scenario.model import load_scenario, scenario_from_dict

    base = load_scenario(repo_root / "scenarios" / "keskin2018.toml")
    raw = {**base.raw, "noise": {"model": "shot-thermal", "background_current_a": 0.0, "temperature_k": 1.0}}
    sc = scenario_from_dict(raw, source="shot.toml")
    net, truth = sc.network(), sc.truth
    per_link = sc.noise_model().sigma_w(link_gains(net, truth))
    coop, alone = bounds(sc)
    assert_allclose(coop, crlb_per_unit(net, truth, per_link, dim=2), rtol=1e-12)
    assert_allclose(alone, crlb_per_unit(net, truth, per_link, dim=2, cooperative=False), rtol=1e-12)
    flat = crlb_per_unit(net, truth, np.full(net.n_links, per_link.mean()), dim=2)
    assert np.abs(coop / flat - 1).max() > 0.01
