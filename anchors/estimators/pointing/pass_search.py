"""PASS: particle-assisted stochastic search for joint position and orientation.

Zhou et al. 2018, Sec. III and Algorithm 1. Each of N_S particles alpha_k(n) = [x; u] carries
its belief phi = p(z | alpha) (eq. 14). Per iteration k:

- estimate (eq. 30): the belief-weighted mean of the particles (softmax of the log-likelihoods);
- global best alpha^GB (eq. 13); local best alpha^LB(n) among N_D detection points (eq. 15) placed
  on a sphere of radius L1 around x (eqs. 17-18) and on a circle of radius L2 around u in the plane
  normal to u (eqs. 19-23, with atan2 for the azimuth [fix]);
- evolution d_k = lambda0 d_{k-1} + lambda1 (alpha^GB - alpha) + lambda2 (alpha^LB - alpha)
  (eqs. 11-12) and candidate alpha^b = alpha + L0 d_k + mu, mu ~ N(0, H^-1) (eqs. 9, 24), with
  poorer particles getting more randomness [default: std by belief rank q, sigma_x =
  0.01 + 0.99 q m, sigma_u = 0.005 + 0.295 q];
- stochastic update (eqs. 25-29): a better candidate is accepted; a worse one with
  p_a = exp(-k (1 - phi^b / phi) / T(phi)), T(phi) / phi = c1 exp(-c2 phi / phi*), computed from
  log-likelihood ratios.

[defaults] L1(k) = 0.9 / sqrt(k) m, L2(k) = 0.5 / sqrt(k), K = 50 iterations. Table I:
lambda = (0.1, 0.4, 0.6), L0 = 0.8, N_S = 20, N_D = 9, c1 = 2, c2 = 0.1. Cost: N_S (N_D + 1) = 200
likelihood evaluations per iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.constraints import Interval, TupleOf
from anchors.estimators.pointing.search import (
    check_problem,
    log_likelihood,
    pointing_estimate,
    project,
    random_states,
)

__all__ = ["Pass", "detection_directions", "acceptance_probability"]


def detection_directions(u: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(..., n_d, 3) Lambda g: unit vectors normal to u (..., 3) at angles theta (..., n_d) (eqs. 19-23).

    Lambda g = R_z(rho) [g1 cos psi, g2, -g1 sin psi] with psi the polar angle and rho the azimuth
    of u (atan2 [fix]), g = [cos theta, sin theta, 0].
    """
    norm = np.linalg.norm(u, axis=-1)
    psi = np.arccos(np.clip(u[..., 2] / norm, -1.0, 1.0))[..., None]
    rho = np.arctan2(u[..., 1], u[..., 0])[..., None]
    g1, g2 = np.cos(theta), np.sin(theta)
    a, bb, c = g1 * np.cos(psi), g2, -g1 * np.sin(psi)
    return np.stack([np.cos(rho) * a - np.sin(rho) * bb, np.sin(rho) * a + np.cos(rho) * bb, c], axis=-1)


def acceptance_probability(k: int, ll_candidate, ll_current, ll_best, c1: float, c2: float) -> np.ndarray:
    """p_a of eqs. 25-29 for a worse candidate, from log-likelihoods (1 for a better one)."""
    ratio = np.exp(np.minimum(ll_candidate - ll_current, 0.0))  # phi^b / phi <= 1
    rel = np.exp(np.minimum(ll_current - ll_best, 0.0))  # phi / phi* <= 1
    return np.exp(-k * (1.0 - ratio) / (c1 * np.exp(-c2 * rel)))  # eq. 27


@dataclass(frozen=True, kw_only=True)
class Pass(PoseEstimator):
    """Particle-assisted stochastic search (Zhou et al. 2018, Algorithm 1, Table I defaults).

    Parameters
    ----------
    particles, detections, iterations : N_S, N_D, K.
    lambdas : (lambda0, lambda1, lambda2) of eq. 12.
    step : L0 of eq. 9.
    radius_x, radius_u : L1(1) (m) and L2(1); L(k) = L(1) / sqrt(k).
    c1, c2 : the temperature of eq. 27.
    sigma_x, sigma_u : (best, worst) std of the random transition by belief rank.
    record_history : keep the per-iteration estimate and the particles.
    """

    particles: int = 20
    detections: int = 9
    iterations: int = 50
    lambdas: tuple[float, float, float] = (0.1, 0.4, 0.6)
    step: float = 0.8
    radius_x: float = 0.9
    radius_u: float = 0.5
    c1: float = 2.0
    c2: float = 0.1
    sigma_x: tuple[float, float] = (0.01, 1.0)
    sigma_u: tuple[float, float] = (0.005, 0.3)

    PARAMETER_CONSTRAINTS = {
        "particles": Interval(int, 1, None),
        "detections": Interval(int, 1, None),
        "iterations": Interval(int, 1, None),
        "lambdas": TupleOf(Interval(float, 0, None), 3),
        "step": Interval(float, 0, None),
        "radius_x": Interval(float, 0, None),
        "radius_u": Interval(float, 0, None),
        "c1": Interval(float, 0, None),
        "c2": Interval(float, 0, None),
        "sigma_x": TupleOf(Interval(float, 0, None), 2),
        "sigma_u": TupleOf(Interval(float, 0, None), 2),
    }

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        check_problem(problem)
        trials, n, nd, room = len(y), self.particles, self.detections, problem.room
        l0, l1, l2 = self.lambdas
        x, u = random_states(rng, (trials, n), room)  # step 1
        ll = log_likelihood(problem, y, x, u)
        d = np.zeros((trials, n, 6))
        rank_q = np.linspace(0.0, 1.0, n)
        hist_x, hist_u, particles = [], [], []
        est_x, est_u = self._weighted(x, u, ll)
        for k in range(1, self.iterations + 1):
            if self.record_history:
                hist_x.append(est_x)
                hist_u.append(est_u)
                particles.append(x.copy())
            best = np.argmax(ll, axis=1)  # eq. 13
            take = np.arange(trials)
            gb = np.concatenate([x[take, best], u[take, best]], axis=-1)[:, None]
            ll_best = ll[take, best][:, None]
            # local detection (eqs. 15-23)
            b = rng.standard_normal((trials, n, nd, 3))
            xd = x[:, :, None] + self.radius_x / np.sqrt(k) * b / np.linalg.norm(b, axis=-1, keepdims=True)
            ud = u[:, :, None] + self.radius_u / np.sqrt(k) * detection_directions(
                u, rng.uniform(0.0, 2 * np.pi, (trials, n, nd)))
            xd, ud = project(xd, ud, room)
            ll_d = log_likelihood(problem, y, xd.reshape(trials, n * nd, 3), ud.reshape(trials, n * nd, 3))
            pick = np.argmax(ll_d.reshape(trials, n, nd), axis=-1)
            lb = np.concatenate([np.take_along_axis(xd, pick[..., None, None], 2)[:, :, 0],
                                 np.take_along_axis(ud, pick[..., None, None], 2)[:, :, 0]], axis=-1)
            alpha = np.concatenate([x, u], axis=-1)
            d = l0 * d + l1 * (gb - alpha) + l2 * (lb - alpha)  # eq. 12
            # random transition by belief rank (eq. 24, [default]); rank 0 = best
            q = rank_q[np.argsort(np.argsort(-ll, axis=1), axis=1)][..., None]
            std_x = self.sigma_x[0] + (self.sigma_x[1] - self.sigma_x[0]) * q
            std_u = self.sigma_u[0] + (self.sigma_u[1] - self.sigma_u[0]) * q
            std = np.concatenate([np.broadcast_to(std_x, (trials, n, 3)), np.broadcast_to(std_u, (trials, n, 3))], -1)
            cand = alpha + self.step * d + std * rng.standard_normal((trials, n, 6))  # eq. 9
            xb, ub = project(cand[..., :3], cand[..., 3:], room)
            ll_b = log_likelihood(problem, y, xb, ub)
            p_a = acceptance_probability(k, ll_b, ll, ll_best, self.c1, self.c2)
            accept = (ll_b >= ll) | (rng.uniform(size=ll.shape) < p_a)  # eqs. 25-29
            x = np.where(accept[..., None], xb, x)
            u = np.where(accept[..., None], ub, u)
            ll = np.where(accept, ll_b, ll)
            est_x, est_u = self._weighted(x, u, ll)  # eq. 30
        extras = {"particles": np.stack(particles + [x])} if self.record_history else {}
        return pointing_estimate(
            problem, y, est_x, est_u, iterations=self.iterations, evaluations=n + self.iterations * n * (nd + 1),
            x_history=np.stack(hist_x + [est_x]) if self.record_history else None,
            u_history=np.stack(hist_u + [est_u]) if self.record_history else None, **extras)

    @staticmethod
    def _weighted(x: np.ndarray, u: np.ndarray, ll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The belief-weighted mean state (eq. 30), weights softmax(ll); u renormalised [default]."""
        w = np.exp(ll - ll.max(axis=1, keepdims=True))
        w /= w.sum(axis=1, keepdims=True)
        return project(np.einsum("tn,tni->ti", w, x), np.einsum("tn,tni->ti", w, u), np.full(3, np.inf))
