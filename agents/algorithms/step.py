"""The result of one update of a set of units, shared by CCGP and CSGP."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StepResult"]


@dataclass(frozen=True, eq=False)
class StepResult:
    x: np.ndarray  # (trials, rows, dim) the new estimates x^(n+1)
    lam: np.ndarray  # (trials, rows) CSGP, (trials, rows, 2) CCGP [nc, c]: the step sizes
    projections: np.ndarray  # (trials, rows) projector evaluations, Armijo trials included
