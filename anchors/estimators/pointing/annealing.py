"""Simulated annealing over alpha = [x; u], the PASS paper's baseline [25] (Zhou et al. 2018, Table I).

Independent chains with a Gaussian random-walk proposal [default: std 0.3 m for x, 0.1 for u];
a better proposal is accepted, a worse one with p_a = exp(-Tem k), Tem = 0.5 (Table I). The
estimate is the best state visited by any chain. [default] 200 chains x 50 iterations, the budget
of PASS and PSO (Table I lists N_S = 140; pass ``chains = 140`` for the literal setting).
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

__all__ = ["SimulatedAnnealing"]


@dataclass(frozen=True, kw_only=True)
class SimulatedAnnealing(PoseEstimator):
    """Parallel-chain simulated annealing.

    Parameters
    ----------
    chains, iterations : number of chains and K.
    temperature : Tem of p_a = exp(-Tem k).
    step_x, step_u : proposal std for x (m) and u.
    record_history : keep the per-iteration best state and the chains.
    """

    chains: int = 200
    iterations: int = 50
    temperature: float = 0.5
    step_x: float = 0.3
    step_u: float = 0.1

    PARAMETER_CONSTRAINTS = {
        "chains": Interval(int, 1, None),
        "iterations": Interval(int, 1, None),
        "temperature": Interval(float, 0, None),
        "step_x": Interval(float, 0, None),
        "step_u": Interval(float, 0, None),
    }

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        check_problem(problem)
        trials, n = len(y), self.chains
        x, u = random_states(rng, (trials, n), problem.room)
        ll = log_likelihood(problem, y, x, u)
        take = np.arange(trials)
        best = np.argmax(ll, axis=1)
        bx, bu, bll = x[take, best], u[take, best], ll[take, best]
        hist_x, hist_u, chains = [], [], []
        for k in range(1, self.iterations + 1):
            if self.record_history:
                hist_x.append(bx)
                hist_u.append(bu)
                chains.append(x.copy())
            xn, un = project(x + self.step_x * rng.standard_normal(x.shape),
                             u + self.step_u * rng.standard_normal(u.shape), problem.room)
            lln = log_likelihood(problem, y, xn, un)
            accept = (lln >= ll) | (rng.uniform(size=ll.shape) < np.exp(-self.temperature * k))
            x, u, ll = np.where(accept[..., None], xn, x), np.where(accept[..., None], un, u), np.where(accept, lln, ll)
            top = np.argmax(ll, axis=1)
            improved = ll[take, top] > bll
            bx = np.where(improved[:, None], x[take, top], bx)
            bu = np.where(improved[:, None], u[take, top], bu)
            bll = np.where(improved, ll[take, top], bll)
        extras = {"particles": np.stack(chains + [x])} if self.record_history else {}
        return pointing_estimate(problem, y, bx, bu, iterations=self.iterations, evaluations=n * (self.iterations + 1),
                                 x_history=np.stack(hist_x + [bx]) if self.record_history else None,
                                 u_history=np.stack(hist_u + [bu]) if self.record_history else None, **extras)
