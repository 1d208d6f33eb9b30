"""A unit's own coarse global search before its first refinement step (csgp-ml, [choice]).

Local Gauss-Newton from the CSGP estimate finds the basin CSGP ended in. Where that is the wrong
one (seen at 1 W with subtractive exponential noise: CSGP 1.8 m off, the refinement stuck at 2 m,
the multistart MLE at 0.06 m), the unit's own cost C_j (eq. 5.9, its terms; agents/unit_links.py)
is lower elsewhere. So, once, each unit evaluates C_j on a grid over the room (batched over
trials, in chunks of grid points) and starts from the best grid point if that beats its current
estimate. The guard still judges the refined result, so at low SNR, where the global minimum of
C_j is noise, the unit keeps its CSGP estimate.
"""

from __future__ import annotations

import numpy as np

from agents.algorithms.box import box_bounds
from agents.unit_links import UnitLinks, link_values

__all__ = ["grid_start", "room_grid"]

_CHUNK = 256  # grid points per batched evaluation (bounds memory at trials * rows * chunk * funcs)


def room_grid(room: np.ndarray, step_m: float) -> np.ndarray:
    """(points, dim) m: the cell centres of a grid of pitch <= step_m over the (finite) box
    ``room`` ((dim,) for [0, room] or (2, dim) for [lo, hi], agents/algorithms/box.py)."""
    lo, hi = box_bounds(room)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("a grid start needs a finite box")
    counts = [max(1, int(np.ceil((b - a) / step_m))) for a, b in zip(lo, hi)]
    axes = [a + (np.arange(n) + 0.5) * ((b - a) / n) for a, b, n in zip(lo, hi, counts)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(lo))


def grid_start(
    links: UnitLinks, rows: np.ndarray, z_rows: np.ndarray, positions: np.ndarray, cov: np.ndarray | None,
    *, room: np.ndarray, step_m: float,
) -> np.ndarray:
    """(trials, rows, dim): the grid point of least C_j where it is below C_j(z_rows), else z_rows."""
    grid = room_grid(np.asarray(room, float), step_m)
    best = link_values(links, rows, z_rows, positions, cov, with_grad=cov is not None).cost()
    start = z_rows.copy()
    trials, n_rows, dim = z_rows.shape
    for lo in range(0, len(grid), _CHUNK):  # chunks of grid points; every chunk is batched over trials
        pts = grid[lo:lo + _CHUNK]
        n = len(pts)
        tiled = links.take_trials(np.repeat(np.arange(trials), n))
        z = np.broadcast_to(pts[None, :, None, :], (trials, n, n_rows, dim)).reshape(trials * n, n_rows, dim)
        rep = lambda a: None if a is None else np.repeat(a, n, axis=0)  # noqa: E731
        cost = link_values(tiled, rows, z, rep(positions), rep(cov), with_grad=cov is not None).cost()
        cost = cost.reshape(trials, n, n_rows)
        k = np.argmin(cost, axis=1)  # (trials, rows)
        c = np.take_along_axis(cost, k[:, None, :], axis=1)[:, 0]
        better = c < best
        start = np.where(better[..., None], pts[k], start)
        best = np.where(better, c, best)
    return start
