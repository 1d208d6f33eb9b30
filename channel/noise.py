"""Measurement noise models and seeded per-link random streams.

Models (Keskin 2018 thesis, Sec. 5.5):
- ``gaussian``: P^ = alpha + eta, eta ~ N(0, sigma^2), fixed sigma (eq. 5.3 noise).
- ``exponential``: subtractive, P^ = alpha - e with e ~ Exp(mean sigma), so every measurement error
  is negative and the true position lies in every Lambertian set (the consistent case of
  Sec. 5.2.2 / eq. 5.13). [vlpnet's choice] mean = std = sigma, as in the thesis's ref. [93].
- ``shot-thermal``: the physical Komine-Nakagawa receiver noise (thesis Sec. 5.5: its ref. [135],
  Ma et al., Eq. 6), Gaussian with a signal-dependent variance: the shot term grows with the
  received power.
- ``outliers``: Gaussian noise plus a positive NLOS bias on a random fraction of the links.
- ``mismatch``: the medium's hardware (transmit powers, Lambertian orders) differs from the
  nominal hardware the estimators assume; the gains themselves change, not just the noise.

Randomness: every link of every epoch has its own stream, a ``numpy.random.Generator`` seeded by
``SeedSequence(seed, spawn_key=(epoch, pd, emitter))`` (``channel.streams`` lists every other
stream). Trial t of a link is draw t of that
stream, so (i) a run with more trials extends a shorter one, (ii) adding or dropping other links
leaves a link's noise unchanged (cooperative and non-cooperative runs share the ceiling noise),
and (iii) the medium of the distributed runtime draws exactly what the local engine draws.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from channel.lambertian import los_gain
from channel.links import link_vectors
from channel.network import Network
from channel.streams import MISMATCH_HARDWARE, stream

__all__ = [
    "NoiseModel", "GaussianNoise", "ExponentialNoise", "ShotThermalNoise", "OutlierNoise", "MismatchNoise",
    "SnrNoise", "TransformsGains", "link_streams", "NOISE_MODELS",
]


def link_streams(seed: int, epoch: int, link_pd: np.ndarray, link_emitter: np.ndarray) -> list[np.random.Generator]:
    """One independent Generator per link, keyed by (seed, epoch, pd index, emitter index)."""
    return [
        stream(seed, epoch, p, e) for p, e in zip(link_pd, link_emitter)
    ]


def _per_link(rngs: Sequence[np.random.Generator], trials: int, method: str) -> np.ndarray:
    """(trials, links) standard draws, column k from stream k."""
    if not rngs:
        return np.zeros((trials, 0))
    return np.stack([getattr(g, method)(trials) for g in rngs], axis=-1)


class NoiseModel(Protocol):
    """What the medium needs from a noise model."""

    name: str

    def sample(self, alpha: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Noisy measurements (trials, links) W for noiseless powers alpha (trials, links)."""

    def sigma_w(self, alpha: np.ndarray) -> np.ndarray:
        """Per-link noise standard deviation (W) used by the Fisher information (eq. 5.12)."""


@dataclass(frozen=True)
class GaussianNoise:
    """Additive zero-mean Gaussian noise with a fixed std ``sigma_w`` (W)."""

    sigma_w_: float
    name: str = "gaussian"

    def sample(self, alpha, rngs):
        return alpha + self.sigma_w_ * _per_link(rngs, alpha.shape[0], "standard_normal")

    def sigma_w(self, alpha):
        return np.full(np.shape(alpha), self.sigma_w_)


@dataclass(frozen=True)
class ExponentialNoise:
    """Subtractive exponential noise, P^ = alpha - e, e ~ Exp(mean ``sigma_w``) (eq. 5.13 regime).

    The Fisher information is taken as that of Gaussian noise with the same std, as the thesis
    compares both noise types against one CRLB.
    """

    sigma_w_: float
    name: str = "exponential"

    def sample(self, alpha, rngs):
        return alpha - self.sigma_w_ * _per_link(rngs, alpha.shape[0], "standard_exponential")

    def sigma_w(self, alpha):
        return np.full(np.shape(alpha), self.sigma_w_)


@dataclass(frozen=True)
class SnrNoise:
    """Additive white Gaussian noise whose std follows from an SNR in dB (Shen 2020, Zhou 2018).

    With ``reference_w`` (Shen, Li, Steendam 2020, eq. 7 and its SNR) the SNR is nominal:
    SNR = (A_R P_t R_p / (2 pi sigma_w))^2, so sigma_w = reference_w / 10^(SNR/20) with
    reference_w = A_R P_t R_p / (2 pi). Without it (Zhou et al. 2018, eq. 46, i.i.d. [vlpnet's choice: the
    literal eq. 46 gives a CRB near 2 m, far from the paper's 0.1 m]) the SNR is that of the mean
    received power: sigma_w^2 = mean over the lit links of alpha^2 / 10^(SNR/10).
    """

    snr_db: float
    reference_w: float | None = None
    name: str = "snr"

    def _sigma(self, alpha: np.ndarray) -> float:
        if self.reference_w is not None:
            return self.reference_w / 10.0 ** (self.snr_db / 20.0)  # Shen 2020 SNR definition
        lit = np.asarray(alpha)[np.asarray(alpha) > 0]
        if lit.size == 0:
            raise ValueError("an SNR relative to the received power needs at least one lit link")
        return float(np.sqrt(np.mean(lit**2) / 10.0 ** (self.snr_db / 10.0)))  # Zhou 2018 eq. 46, i.i.d.

    def sample(self, alpha, rngs):
        return alpha + self._sigma(alpha) * _per_link(rngs, alpha.shape[0], "standard_normal")

    def sigma_w(self, alpha):
        return np.full(np.shape(alpha), self._sigma(alpha))


NOISE_MODELS = {"gaussian": GaussianNoise, "exponential": ExponentialNoise}


# --- shot plus thermal noise (Komine-Nakagawa) ------------------------------------------------

ELEMENTARY_CHARGE_C = 1.602176634e-19  # q
BOLTZMANN_J_PER_K = 1.380649e-23  # k_B
# [vlpnet's choice] the bandwidth that makes the background shot noise equal the thesis's
# calibrated sigma = 1.336e-8 W (with sigma_P = sigma_I / R_p); Komine's 100 MHz gives 6.8e-7 W,
# which contradicts the thesis's 43/14 cm CRLB gains.
CALIBRATED_BANDWIDTH_HZ = 5.667e4


@dataclass(frozen=True)
class ShotThermalNoise:
    """Gaussian receiver noise with the Komine-Nakagawa variance (thesis Sec. 5.5; Ma et al. Eq. 6).

    Photocurrent variance (A^2) at received optical power P_r = alpha (W):

        sigma_I^2 = 2 q R_p P_r B + 2 q I_bg I_2 B                      (signal and background shot)
                  + 8 pi k T / G * eta A I_2 B^2                          (feedback-resistor thermal)
                  + 16 pi^2 k T Gamma / g_m * eta^2 A^2 I_3 B^3           (FET channel thermal)

    Measurement domain: the units measure optical power, P^ = i / R_p, so the noise std in W is
    sigma_P = sigma_I / R_p [vlpnet's choice]. The shot term makes
    sigma depend on each link's own power, so ``sigma_w(alpha)`` is per link and the Fisher
    information must be evaluated with it at the true alpha. A is this model's detector area
    (the capacitance scales with it), not each PD's area.
    """

    responsivity_a_per_w: float = 0.54  # R_p
    background_current_a: float = 5.1e-3  # I_bg (5100 uA)
    i2: float = 0.562  # noise-bandwidth factor I_2
    i3: float = 0.0868  # noise-bandwidth factor I_3
    temperature_k: float = 295.0  # T_K
    open_loop_gain: float = 10.0  # G
    capacitance_f_per_m2: float = 1.12e-6  # eta = 112 pF/cm^2
    channel_noise_factor: float = 1.5  # Gamma
    transconductance_s: float = 0.03  # g_m = 30 mS
    bandwidth_hz: float = CALIBRATED_BANDWIDTH_HZ  # B
    area_m2: float = 1e-4  # A = 1 cm^2
    name: str = "shot-thermal"

    def current_variance_a2(self, alpha: np.ndarray) -> np.ndarray:
        """sigma_I^2 (A^2) of the photocurrent at received powers alpha (W), any shape."""
        q, k_t, b = ELEMENTARY_CHARGE_C, BOLTZMANN_J_PER_K * self.temperature_k, self.bandwidth_hz
        eta_a = self.capacitance_f_per_m2 * self.area_m2
        shot = 2 * q * self.responsivity_a_per_w * np.clip(alpha, 0.0, None) * b  # signal shot
        background = 2 * q * self.background_current_a * self.i2 * b  # background shot
        feedback = 8 * np.pi * k_t / self.open_loop_gain * eta_a * self.i2 * b**2  # thermal, feedback
        fet = 16 * np.pi**2 * k_t * self.channel_noise_factor / self.transconductance_s * eta_a**2 * self.i3 * b**3
        return shot + background + feedback + fet  # sigma_I^2 (Komine-Nakagawa form)

    def sigma_w(self, alpha):
        """Per-link std (W) in the optical-power domain: sigma_I / R_p."""
        return np.sqrt(self.current_variance_a2(np.asarray(alpha, float))) / self.responsivity_a_per_w

    def sample(self, alpha, rngs):
        return alpha + self.sigma_w(alpha) * _per_link(rngs, alpha.shape[0], "standard_normal")


# --- heavy-tailed NLOS outliers ---------------------------------------------------------------

_BIAS_MOMENTS = {  # (E[b], E[b^2]) of the bias distribution in units of its scale s
    "exponential": (1.0, 2.0),  # Exp(mean s)
    "uniform": (1.0, 4.0 / 3.0),  # U[0, 2s]
    "constant": (1.0, 1.0),  # b = s
}


@dataclass(frozen=True)
class OutlierNoise:
    """Gaussian noise plus a positive NLOS bias on a random fraction of the links.

    P^ = alpha + eta + z b, with eta ~ N(0, sigma^2), z ~ Bernoulli(fraction) drawn afresh for every
    link and trial (a reflection off a wall or a passer-by adds light that did not come straight
    from the LED, so the bias is never negative), and b >= 0 with mean ``bias_w``: exponential
    (heavy tail), uniform on [0, 2 bias_w], or constant. Mean fraction E[b], variance
    sigma^2 + fraction E[b^2] - (fraction E[b])^2.

    The Gaussian part uses each link's own stream exactly as ``GaussianNoise`` does (fraction 0
    reproduces it draw for draw); z and b come from two streams spawned from the link's stream.
    ``sigma_w`` is the Gaussian std: the estimators and the CRLB assume the nominal LOS model.
    """

    sigma_w_: float
    fraction: float = 0.1
    bias_w: float = 1e-7
    bias: Literal["exponential", "uniform", "constant"] = "exponential"
    name: str = "outliers"

    def _bias(self, g: np.random.Generator, trials: int) -> np.ndarray:
        if self.bias == "exponential":
            return self.bias_w * g.standard_exponential(trials)
        if self.bias == "uniform":
            return 2.0 * self.bias_w * g.random(trials)
        return np.full(trials, self.bias_w)

    def moments(self) -> tuple[float, float]:
        """(mean, variance) of the total noise P^ - alpha, W and W^2."""
        m1, m2 = _BIAS_MOMENTS[self.bias]
        mean = self.fraction * m1 * self.bias_w
        return mean, self.sigma_w_**2 + self.fraction * m2 * self.bias_w**2 - mean**2

    def sample(self, alpha, rngs):
        trials = alpha.shape[0]
        gauss = _per_link(rngs, trials, "standard_normal")
        children = [g.spawn(2) for g in rngs]
        nlos = _per_link([c[0] for c in children], trials, "random") < self.fraction
        bias = np.stack([self._bias(c[1], trials) for c in children], axis=-1) if rngs else np.zeros((trials, 0))
        return alpha + self.sigma_w_ * gauss + np.where(nlos, bias, 0.0)

    def sigma_w(self, alpha):
        return np.full(np.shape(alpha), self.sigma_w_)


# --- hardware mismatch ------------------------------------------------------------------------

@runtime_checkable
class TransformsGains(Protocol):
    """A noise model that also changes the noiseless gains the medium sees (its own hardware)."""

    def true_gains(self, network: Network, truth: np.ndarray, *, seed: int, trials: int, epoch: int = 0) -> np.ndarray:
        """(trials, links) W noiseless powers under the medium's hardware."""


@dataclass(frozen=True)
class MismatchNoise:
    """Model mismatch: the medium's LEDs are not the ones the estimators assume.

    The estimators (and the CRLB) see the nominal network. The medium generates each trial's
    measurements with perturbed hardware: every emitter e (ceiling LED or unit LED) gets

        P_T,e' = P_T,e (1 + power_fraction u),   m_e' = m_e (1 + order_fraction v)

    where, with ``perturbation = "random"``, u, v ~ U(-1, 1) are drawn per emitter and trial
    (a tolerance: mean factor 1, variance fraction^2 / 3), and with ``"fixed"`` u = v = 1 (a
    systematic miscalibration by exactly that fraction). The true gains are then eq. 5.6 with the
    perturbed P_T and m, and ``base`` adds its noise on top of them. Each emitter draws (u, v)
    for trial t as row t of its own stream, (seed, MISMATCH_HARDWARE, e) in ``channel.streams``:
    hardware does not change from epoch to epoch, and the base noise stays the same stream-for-stream as without
    mismatch.
    """

    base: NoiseModel
    power_fraction: float = 0.1
    order_fraction: float = 0.0
    perturbation: Literal["random", "fixed"] = "random"
    name: str = "mismatch"

    def hardware_factors(self, seed: int, n_emitters: int, trials: int) -> tuple[np.ndarray, np.ndarray]:
        """(trials, emitters) multiplicative factors of the transmit power and the Lambertian order."""
        u = np.ones((trials, n_emitters, 2))
        if self.perturbation == "random":
            for e in range(n_emitters):  # one stream per emitter (setup, not a hot path)
                g = stream(seed, MISMATCH_HARDWARE, e)
                u[:, e] = g.uniform(-1.0, 1.0, (trials, 2))
        return 1.0 + self.power_fraction * u[..., 0], 1.0 + self.order_fraction * u[..., 1]

    def true_gains(self, network: Network, truth: np.ndarray, *, seed: int, trials: int, epoch: int = 0) -> np.ndarray:
        """(trials, links) W noiseless powers with the perturbed hardware (eq. 5.6)."""
        power_f, order_f = self.hardware_factors(seed, len(network.emitter_ids), trials)
        e, p = network.link_emitter, network.link_pd
        d = link_vectors(network, np.asarray(truth, float))  # (links, 3)
        return los_gain(  # eq. 5.6 with the medium's P_T and m
            d, network.emitter_normal[e], network.pd_normal[p], network.emitter_order[e] * order_f[:, e],
            network.emitter_power_w[e] * power_f[:, e], network.pd_area_m2[p],
        )

    def sample(self, alpha, rngs):
        return self.base.sample(alpha, rngs)

    def sigma_w(self, alpha):
        return self.base.sigma_w(alpha)
