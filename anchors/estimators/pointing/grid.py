"""Grid search over alpha = [x; u] at a fixed evaluation budget (the BFS-aided MLE of Zhou et al.
2018, scaled).

The paper's brute-force search uses 50 points per dimension over 6-D (50^6 ~ 1.6e10 evaluations,
129437 s) and leaves it out of its figures (footnote 5). [default] Here the grid spends the budget
of PASS: an n_xy x n_xy x n_z grid of positions (cell centres) times n_u directions spread evenly on
the upper hemisphere (a Fibonacci lattice); 10 x 10 x 5 x 20 = 10,000 evaluations. The estimate is
the best grid point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import EstimateResult, PoseEstimator, PoseProblem
from anchors.estimators.constraints import Interval
from anchors.estimators.pointing.search import check_problem, log_likelihood, pointing_estimate

__all__ = ["GridSearch", "hemisphere_directions"]

_CHUNK = 2000  # grid points per likelihood batch (bounds memory)


def hemisphere_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly on the upper hemisphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - k / n  # uniform in (0, 1]: equal-area bands
    phi = np.pi * (1.0 + 5**0.5) * k
    rho = np.sqrt(1.0 - z**2)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)


@dataclass(frozen=True, kw_only=True)
class GridSearch(PoseEstimator):
    """Exhaustive search over a regular position grid times a set of directions.

    Parameters
    ----------
    n_xy, n_z : cells per horizontal axis and along z.
    n_u : directions on the upper hemisphere.
    record_history : keep the one-point history.
    """

    n_xy: int = 10
    n_z: int = 5
    n_u: int = 20

    PARAMETER_CONSTRAINTS = {"n_xy": Interval(int, 1, None), "n_z": Interval(int, 1, None), "n_u": Interval(int, 1, None)}

    def _estimate(self, y: np.ndarray, problem: PoseProblem, *, rng: np.random.Generator) -> EstimateResult:
        check_problem(problem)
        room, trials = problem.room, len(y)
        axes = [(np.arange(n) + 0.5) / n * size for n, size in zip((self.n_xy, self.n_xy, self.n_z), room)]
        xs = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        us = hemisphere_directions(self.n_u)
        grid_x = np.repeat(xs, len(us), axis=0)
        grid_u = np.tile(us, (len(xs), 1))
        best_ll = np.full(trials, -np.inf)
        best = np.zeros(trials, int)
        for start in range(0, len(grid_x), _CHUNK):
            gx = np.broadcast_to(grid_x[start:start + _CHUNK], (trials, min(_CHUNK, len(grid_x) - start), 3))
            gu = np.broadcast_to(grid_u[start:start + _CHUNK], gx.shape)
            ll = log_likelihood(problem, y, gx, gu)
            top = np.argmax(ll, axis=1)
            better = ll[np.arange(trials), top] > best_ll
            best = np.where(better, start + top, best)
            best_ll = np.where(better, ll[np.arange(trials), top], best_ll)
        x, u = grid_x[best], grid_u[best]
        return pointing_estimate(problem, y, x, u, iterations=1, evaluations=len(grid_x),
                                 x_history=x[None] if self.record_history else None,
                                 u_history=u[None] if self.record_history else None)
