"""Specification of the noise models and of the per-link random streams (thesis Sec. 5.5).

Statistical bounds are 5 standard errors over N = 20000 draws per link: for the sample mean
sigma / sqrt(N); for the sample std sigma / sqrt(2N) (Gaussian) and sigma sqrt(2 / N)
(exponential: var(s^2) = (mu_4 - sigma^4) / N with mu_4 = 9 sigma^4).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from channel.links import link_gains
from channel.measurements import draw_measurements
from channel.network import Network
from channel.noise import ExponentialNoise, GaussianNoise

N_DRAWS = 20_000
NOISES = [GaussianNoise, ExponentialNoise]


@pytest.fixture
def seed(rng) -> int:
    return int(rng.integers(2**31))


def _errors(net, truth, noise, seed, trials, **kw):
    return draw_measurements(net, truth, noise, seed=seed, trials=trials, **kw) - link_gains(net, truth)


def test_gaussian_noise_has_zero_mean_and_std_sigma(thesis_network, truth, sigma_w, seed):
    net = thesis_network()
    err = _errors(net, truth, GaussianNoise(sigma_w), seed, N_DRAWS)
    assert err.shape == (N_DRAWS, net.n_links)
    assert np.all(np.abs(err.mean(axis=0)) < 5 * sigma_w / np.sqrt(N_DRAWS))
    assert np.all(np.abs(err.std(axis=0) - sigma_w) < 5 * sigma_w / np.sqrt(2 * N_DRAWS))
    assert np.any(err > 0) and np.any(err < 0)


def test_exponential_noise_is_negative_with_mean_minus_sigma_and_std_sigma(thesis_network, truth, sigma_w, seed):
    net = thesis_network()
    err = _errors(net, truth, ExponentialNoise(sigma_w), seed, N_DRAWS)
    assert np.all(err < 0.0)  # subtractive: P^ <= alpha, the consistent case of eq. 5.13
    assert np.all(np.abs(err.mean(axis=0) + sigma_w) < 5 * sigma_w / np.sqrt(N_DRAWS))
    assert np.all(np.abs(err.std(axis=0) - sigma_w) < 5 * sigma_w * np.sqrt(2 / N_DRAWS))


@pytest.mark.parametrize("noise_cls", NOISES)
def test_noise_links_are_uncorrelated(thesis_network, truth, sigma_w, seed, noise_cls):
    # Independent streams per link: every off-diagonal sample correlation within 5 / sqrt(N).
    net = thesis_network()
    corr = np.corrcoef(_errors(net, truth, noise_cls(sigma_w), seed, N_DRAWS), rowvar=False)
    off = corr[~np.eye(net.n_links, dtype=bool)]
    assert np.all(np.abs(off) < 5 / np.sqrt(N_DRAWS))


@pytest.mark.parametrize("noise_cls", NOISES)
def test_draw_measurements_trial_prefix_is_stable(thesis_network, truth, sigma_w, seed, noise_cls):
    # Trial t of a link is draw t of that link's stream: a longer run extends a shorter one.
    net = thesis_network()
    long = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=200)
    short = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=50)
    assert_array_equal(long[:50], short)


@pytest.mark.parametrize("noise_cls", NOISES)
def test_draw_measurements_dropping_links_leaves_other_links_unchanged(thesis_network, truth, sigma_w, seed, noise_cls):
    # Cooperative and noncooperative runs share the ceiling noise: removing links (here the two
    # cooperative links and one ceiling link) does not change any other link's draws.
    net = thesis_network()
    keep = ~net.link_is_coop
    keep[4] = False
    full = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=100)
    sub = draw_measurements(net.subset_links(keep), truth, noise_cls(sigma_w), seed=seed, trials=100)
    assert sub.shape == (100, np.count_nonzero(keep))
    # Same draws: equal up to the rounding of alpha (einsum over a different link set may differ
    # by 1 ulp, ~1e-22 W); another draw would differ by ~sigma = 1.3e-8 W.
    assert_allclose(sub, full[:, keep], rtol=0, atol=1e-6 * sigma_w)


@pytest.mark.parametrize("noise_cls", NOISES)
def test_draw_measurements_follow_the_link_not_its_position(thesis_network, truth, sigma_w, seed, noise_cls):
    # Streams are keyed by (PD, emitter): listing the links in another order permutes the columns.
    net = thesis_network()
    order = np.arange(net.n_links)[::-1]
    permuted = Network(**{**net.__dict__, "link_pd": net.link_pd[order], "link_emitter": net.link_emitter[order]})
    a = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=30)
    b = draw_measurements(permuted, truth, noise_cls(sigma_w), seed=seed, trials=30)
    assert_allclose(b, a[:, order], rtol=0, atol=1e-6 * sigma_w)  # up to 1-ulp rounding of alpha


@pytest.mark.parametrize("noise_cls", NOISES)
def test_draw_measurements_epochs_and_seeds_differ(thesis_network, truth, sigma_w, seed, noise_cls):
    net = thesis_network()
    noise = noise_cls(sigma_w)
    base = draw_measurements(net, truth, noise, seed=seed, trials=100, epoch=0)
    other_epoch = draw_measurements(net, truth, noise, seed=seed, trials=100, epoch=1)
    other_seed = draw_measurements(net, truth, noise, seed=seed + 1, trials=100, epoch=0)
    assert np.all(base != other_epoch)
    assert np.all(base != other_seed)


@pytest.mark.parametrize("noise_cls", NOISES)
def test_draw_measurements_same_seed_is_reproducible(thesis_network, truth, sigma_w, seed, noise_cls):
    net = thesis_network()
    a = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=100, epoch=3)
    b = draw_measurements(net, truth, noise_cls(sigma_w), seed=seed, trials=100, epoch=3)
    assert_array_equal(a, b)
