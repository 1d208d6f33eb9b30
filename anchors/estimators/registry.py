"""The single-receiver pose estimators by name (``vlpnet locate --estimator NAME``).

Each entry is a ``PoseEstimator`` class, a frozen keyword-only dataclass that builds from
defaults and declares the constraints of its parameters (``parameter_constraints()``).
``ESTIMATES_ORIENTATION`` names the ones that also estimate the orientation (the others assume
R = I); ``POINTING_MODEL`` the ones that need the one-PD receiver of Zhou et al. 2018.
"""

from __future__ import annotations

from anchors.estimators.pointing.annealing import SimulatedAnnealing
from anchors.estimators.base import PoseEstimator
from anchors.estimators.pointing.grid import GridSearch
from anchors.estimators.pointing.pass_search import Pass
from anchors.estimators.pointing.pso import ParticleSwarm
from anchors.estimators.spo.baseline import NewtonRaphson, SpoBaseline
from anchors.estimators.spo.dlt import SpoDlt
from anchors.estimators.spo.gauss_newton import SpoGaussNewton
from anchors.estimators.spo.interior_point import SpoInteriorPoint
from anchors.estimators.pointing.trilateration import Trilateration

__all__ = ["POSE_ESTIMATORS", "ESTIMATES_ORIENTATION", "POINTING_MODEL", "make_pose_estimator"]

POSE_ESTIMATORS: dict[str, type[PoseEstimator]] = {
    "spo-dlt": SpoDlt,
    "spo-gn": SpoGaussNewton,
    "spo-ipm": SpoInteriorPoint,
    "spo-baseline": SpoBaseline,
    "pass": Pass,
    "pso": ParticleSwarm,
    "sa": SimulatedAnnealing,
    "grid": GridSearch,
    "newton": NewtonRaphson,
    "trilateration": Trilateration,
}
ESTIMATES_ORIENTATION = frozenset({"spo-dlt", "spo-gn", "spo-ipm", "pass", "pso", "sa", "grid"})
POINTING_MODEL = frozenset({"pass", "pso", "sa", "grid"})


def make_pose_estimator(name: str, **params) -> PoseEstimator:
    """An estimator by name; ValueError naming the known ones for an unknown name."""
    if name not in POSE_ESTIMATORS:
        raise ValueError(f"unknown pose estimator {name!r}; choose one of {', '.join(POSE_ESTIMATORS)}")
    return POSE_ESTIMATORS[name](**params)
