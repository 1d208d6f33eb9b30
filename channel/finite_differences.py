"""Central finite differences of the channel models: the check every analytic Jacobian gets."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["central_differences", "relative_jacobian_error"]


def central_differences(
    fun: Callable[[np.ndarray], np.ndarray], dim: int, step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """(jacobian (..., dim), lit (...,)) of fun(delta (dim,)) -> (...,) at delta = 0.

    ``lit`` is True where every evaluation is positive, i.e. where no link switched on or off
    (a FOV edge) inside the step.
    """
    cols, lit = [], None
    for k in range(dim):
        e = np.zeros(dim)
        e[k] = step
        plus, minus = fun(e), fun(-e)
        on = (plus > 0) & (minus > 0)
        lit = on if lit is None else lit & on
        cols.append((plus - minus) / (2 * step))
    return np.stack(cols, axis=-1), lit


def relative_jacobian_error(analytic: np.ndarray, fun: Callable[[np.ndarray], np.ndarray], step: float = 1e-6) -> float:
    """Max over lit links of ||analytic - central differences|| / ||central differences||."""
    fd, lit = central_differences(fun, analytic.shape[-1], step)
    lit &= np.linalg.norm(fd, axis=-1) > 0
    return float(np.max(np.linalg.norm(analytic[lit] - fd[lit], axis=-1) / np.linalg.norm(fd[lit], axis=-1)))
