"""Measurement noise models and seeded per-link random streams.

Models (thesis Sec. 5.5, spec/seed004_ch5.md §5):
- ``gaussian``: P^ = alpha + eta, eta ~ N(0, sigma^2), fixed sigma (eq. 5.3 noise).
- ``exponential``: subtractive, P^ = alpha - e with e ~ Exp(mean sigma), so every measurement error
  is negative and the true position lies in every Lambertian set (the consistent case of
  Sec. 5.2.2 / eq. 5.13). [choice, spec §5] mean = std = sigma, "as in [93]".

Randomness: every link of every epoch has its own stream, a ``numpy.random.Generator`` seeded by
``SeedSequence(seed, spawn_key=(epoch, pd, emitter))``. Trial t of a link is draw t of that
stream, so (i) a run with more trials extends a shorter one, (ii) adding or dropping other links
leaves a link's noise unchanged (cooperative and non-cooperative runs share the ceiling noise),
and (iii) the medium of the distributed runtime draws exactly what the local engine draws.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["NoiseModel", "GaussianNoise", "ExponentialNoise", "SnrNoise", "link_streams", "NOISE_MODELS"]


def link_streams(seed: int, epoch: int, link_pd: np.ndarray, link_emitter: np.ndarray) -> list[np.random.Generator]:
    """One independent Generator per link, keyed by (seed, epoch, pd index, emitter index)."""
    return [
        np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(epoch, int(p), int(e)))))
        for p, e in zip(link_pd, link_emitter)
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
    """Additive white Gaussian noise whose std follows from an SNR in dB (seeds 001 and 002).

    With ``reference_w`` (seed 001, spec/seed001.md §1.4) the SNR is nominal:
    SNR = (A_R P_t R_p / (2 pi sigma_w))^2, so sigma_w = reference_w / 10^(SNR/20) with
    reference_w = A_R P_t R_p / (2 pi). Without it (seed 002 eq. 46 [default A1]) the SNR is that of
    the mean received power: sigma_w^2 = mean over the lit links of alpha^2 / 10^(SNR/10).
    """

    snr_db: float
    reference_w: float | None = None
    name: str = "snr"

    def _sigma(self, alpha: np.ndarray) -> float:
        if self.reference_w is not None:
            return self.reference_w / 10.0 ** (self.snr_db / 20.0)  # seed 001 SNR definition
        lit = np.asarray(alpha)[np.asarray(alpha) > 0]
        if lit.size == 0:
            raise ValueError("an SNR relative to the received power needs at least one lit link")
        return float(np.sqrt(np.mean(lit**2) / 10.0 ** (self.snr_db / 10.0)))  # seed 002 eq. 46 [A1]

    def sample(self, alpha, rngs):
        return alpha + self._sigma(alpha) * _per_link(rngs, alpha.shape[0], "standard_normal")

    def sigma_w(self, alpha):
        return np.full(np.shape(alpha), self._sigma(alpha))


NOISE_MODELS = {"gaussian": GaussianNoise, "exponential": ExponentialNoise}
