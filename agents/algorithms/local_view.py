"""What unit j sees at the start of its update: the point x~ = P_Gamma_j(x_j) of Alg. 2 and its
Lambertian functions evaluated there, with the latest known neighbour positions.

Both CCGP (Alg. 4) and CSGP (Alg. 5) start from this view (eqs. 5.47 and 5.55).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.projector import project_halfspaces
from agents.sets import LambertianSets, SetValues, lambertian_values, with_heights

__all__ = ["LocalView", "local_view"]


@dataclass(frozen=True, eq=False)
class LocalView:
    rows: np.ndarray  # (rows,) unit indices being updated
    x: np.ndarray  # (trials, rows, dim) x~ after Alg. 2
    y: np.ndarray  # (trials, rows, funcs, 3) LED locations with the latest neighbour positions
    values: SetValues  # at x~
    sets: LambertianSets

    def g_at(self, points: np.ndarray, t: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Each function's value at its own trial point, for (trial, row) pairs (t, r).

        points : (pairs, funcs, dim) -> (pairs, funcs).
        """
        s, units = self.sets, self.rows[r]
        heights = None if s.heights is None else s.heights[units][:, None]
        p = with_heights(points, heights)
        return lambertian_values(
            p, self.y[t, r], s.n_r[units], s.k[units], s.c0[t, units], eps=s.eps, dim=s.dim, with_grad=False
        ).g


def local_view(sets: LambertianSets, rows: np.ndarray, z_rows: np.ndarray, positions: np.ndarray) -> LocalView:
    """Project z_rows (trials, rows, dim) onto Gamma_j (Alg. 2) and evaluate every function there.

    positions : (trials, units, 3) m, the latest estimates of all units known to the caller
    (n^ of eqs. 5.49-5.51 is the caller's choice of what it puts here).
    """
    x = project_halfspaces(z_rows, sets.hs_a[rows], sets.hs_b[rows])  # eqs. 5.47 / 5.55
    y = sets.led_locations(rows, positions)
    p = with_heights(x[:, :, None, :], None if sets.heights is None else sets.heights[rows][None, :, None])
    values = lambertian_values(p, y, sets.n_r[rows], sets.k[rows], sets.c0[:, rows], eps=sets.eps, dim=sets.dim)
    return LocalView(rows=rows, x=x, y=y, values=values, sets=sets)
