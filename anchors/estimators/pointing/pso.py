"""Particle swarm optimisation over alpha = [x; u], the PASS paper's baseline [22] (Zhou et al.
2018, Table I).

v <- lambda0 v + 1.8 r1 (g - alpha) + 0.9 r2 (p - alpha), alpha <- alpha + v, with r1, r2 ~ U[0, 1]
per dimension and iteration [default], g the global and p the personal best; N_S = 200,
K = 50, lambda0 = 0.2 (Table I). The estimate is the global best. Budget N_S (K + 1) evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.constraints import Interval
from anchors.estimators.pointing.search import (
    check_problem,
    log_likelihood,
    pointing_estimate,
    project,
    random_states,
)

__all__ = ["ParticleSwarm"]


@dataclass(frozen=True, kw_only=True)
class ParticleSwarm(PoseEstimator):
    """Global-best PSO (defaults of Zhou et al. 2018, Table I).

    Parameters
    ----------
    particles, iterations : N_S, K.
    inertia, social, cognitive : lambda0 and the scales of the global and personal terms.
    record_history : keep the per-iteration global best and the particles.
    """

    particles: int = 200
    iterations: int = 50
    inertia: float = 0.2
    social: float = 1.8
    cognitive: float = 0.9

    PARAMETER_CONSTRAINTS = {
        "particles": Interval(int, 1, None),
        "iterations": Interval(int, 1, None),
        "inertia": Interval(float, 0, None),
        "social": Interval(float, 0, None),
        "cognitive": Interval(float, 0, None),
    }

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        check_problem(problem)
        trials, n = len(y), self.particles
        x, u = random_states(rng, (trials, n), problem.room)
        alpha = np.concatenate([x, u], axis=-1)
        v = np.zeros_like(alpha)
        ll = log_likelihood(problem, y, x, u)
        p_best, p_ll = alpha.copy(), ll.copy()
        hist, particles = [], []
        for _ in range(self.iterations):
            g = p_best[np.arange(trials), np.argmax(p_ll, axis=1)][:, None]
            if self.record_history:
                hist.append(g[:, 0])
                particles.append(alpha[..., :3].copy())
            r1, r2 = rng.uniform(size=(2, *alpha.shape))
            v = self.inertia * v + self.social * r1 * (g - alpha) + self.cognitive * r2 * (p_best - alpha)
            xn, un = project(alpha[..., :3] + v[..., :3], alpha[..., 3:] + v[..., 3:], problem.room)
            alpha = np.concatenate([xn, un], axis=-1)
            ll = log_likelihood(problem, y, xn, un)
            better = ll > p_ll
            p_best, p_ll = np.where(better[..., None], alpha, p_best), np.where(better, ll, p_ll)
        g = p_best[np.arange(trials), np.argmax(p_ll, axis=1)]
        extras = {"particles": np.stack(particles + [alpha[..., :3]])} if self.record_history else {}
        hist = np.stack(hist + [g]) if self.record_history else None
        return pointing_estimate(problem, y, g[:, :3], g[:, 3:], iterations=self.iterations,
                                 evaluations=n * (self.iterations + 1),
                                 x_history=None if hist is None else hist[..., :3],
                                 u_history=None if hist is None else hist[..., 3:], **extras)
