"""Cooperative runs started from single-receiver pose estimates ([algorithm] init = "rss-ml" |
"spo" | "pass"): each unit localises itself from its own ceiling links first."""

from __future__ import annotations

import numpy as np

from anchors.estimators.registry import make_pose_estimator
from anchors.initialisation import POSE_INITIALISERS, pose_start
from coordinator.scenario.pose_problem import pose_setup, scatter_links
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import Scenario
from channel.streams import POSE_STARTS, stream

__all__ = ["pose_initial"]


def pose_initial(scenario: Scenario, measurements: np.ndarray, init: str) -> np.ndarray:
    """(trials, units, dim) starts; a unit without a ceiling link starts at the room centre."""
    name, unknown = POSE_INITIALISERS[init]
    estimator = make_pose_estimator(name)
    trials, dim = measurements.shape[0], scenario.dimension
    z0 = np.broadcast_to(scenario.room[:dim] / 2.0, (trials, scenario.network().n_units, dim)).copy()
    for j, unit in enumerate(scenario.unit_ids):
        try:
            setup = pose_setup(scenario, unit, observe="links", world_frame=not unknown)
        except ScenarioError:
            continue
        y, _ = scatter_links(scenario, setup, measurements)
        rng = stream(scenario.seed, POSE_STARTS, j)
        try:
            z0[:, j] = pose_start(estimator, setup.problem, y, rng=rng, dim=dim)
        except ValueError as exc:  # e.g. PASS on a unit with several PDs
            raise ScenarioError(scenario.source, "algorithm.init", f"{init!r} cannot start unit {unit!r}: {exc}") from None
    return z0
