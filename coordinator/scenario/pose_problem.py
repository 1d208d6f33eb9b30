"""A scenario unit as a single-receiver pose problem (Shen, Li, Steendam 2020; Zhou et al. 2018), and its measurements.

The problem holds the unit's hardware in its body frame (world frame for a unit without an
orientation, whose rotation is then I) and the anchors. Measurements use the link streams of
``channel.noise`` keyed by the scenario's PD and emitter indices, so a link present in the
scenario network carries exactly the noise the cooperative run draws for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anchors.estimators.base import PoseProblem
from channel.noise import NoiseModel, link_streams
from channel.pose.receiver import PoseModel, pose_gains
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import Scenario

__all__ = ["PoseSetup", "locate_unit", "pose_setup", "draw_pose_measurements", "scatter_links"]


@dataclass(frozen=True, eq=False)
class PoseSetup:
    """A pose problem with its truth and where its PDs and LEDs sit in the scenario network."""

    problem: PoseProblem
    unit: str
    r_true: np.ndarray  # (3,) m
    R_true: np.ndarray  # (3, 3)
    pd_index: np.ndarray  # (pds,) network PD indices
    emitter_index: np.ndarray  # (leds,) network emitter indices (the anchors)
    noise: NoiseModel


def locate_unit(scenario: Scenario) -> str:
    """The unit to locate: [locate] unit, else the first unit with an orientation, else the first."""
    spec = scenario.spec
    if spec.locate.unit is not None:
        if spec.locate.unit not in scenario.unit_ids:
            raise ScenarioError(scenario.source, "locate.unit", f"no unit with id {spec.locate.unit!r}")
        return spec.locate.unit
    return next((u.id for u in spec.units if u.orientation is not None), scenario.unit_ids[0])


def scatter_links(scenario: Scenario, setup: PoseSetup, link_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(trials, pds, leds) values and the (pds, leds) mask of the unit's ceiling links.

    link_values : (trials, links), e.g. the measurements of a cooperative run.
    """
    net = scenario.network()
    pd_pos = {int(p): k for k, p in enumerate(setup.pd_index)}
    led_pos = {int(e): k for k, e in enumerate(setup.emitter_index)}
    rows = [(n, pd_pos[int(p)], led_pos[int(e)]) for n, (p, e) in enumerate(zip(net.link_pd, net.link_emitter))
            if int(p) in pd_pos and int(e) in led_pos]
    out = np.zeros((len(link_values), len(setup.pd_index), len(setup.emitter_index)))
    mask = np.zeros(out.shape[1:], bool)
    if rows:
        n, j, i = map(np.array, zip(*rows))
        out[:, j, i] = np.asarray(link_values)[:, n]
        mask[j, i] = True
    return out, mask


def pose_setup(
    scenario: Scenario, unit: str | None = None, *, observe: str | None = None, world_frame: bool = False
) -> PoseSetup:
    """The pose problem of ``unit`` (default ``locate_unit``) with [locate] observe unless given.

    world_frame : describe the hardware in the world frame with R = I (the orientation known).
    """
    unit = unit or locate_unit(scenario)
    j = scenario.unit_ids.index(unit)
    spec_unit = scenario.spec.units[j]
    net = scenario.network()
    anchors = net.anchor_indices
    pds = np.flatnonzero(net.pd_unit == j)
    if spec_unit.orientation is None or world_frame:
        R = np.eye(3)
        offset, normal = net.pd_offset[pds], net.pd_normal[pds]
    else:
        R = spec_unit.orientation.rotation().as_matrix()
        offset, normal = net.pd_offset[pds] @ R, net.pd_normal[pds] @ R  # world -> body: R^T v
    model = PoseModel(
        led_position=net.emitter_offset[anchors], led_normal=net.emitter_normal[anchors],
        led_power_w=net.emitter_power_w[anchors], led_order=net.emitter_order[anchors],
        led_cos_fov=np.cos(np.radians([a.fov_deg for a in scenario.spec.anchors])),
        pd_offset=offset, pd_normal=normal, pd_area_m2=net.pd_area_m2[pds],
        pd_cos_fov=np.cos(np.radians([pd.fov_deg for pd in spec_unit.pds])),
    )
    r = scenario.truth[j]
    noise = scenario.noise_model()
    setup = PoseSetup(PoseProblem(model, np.ones((len(pds), len(anchors)), bool), 1.0, scenario.room),
                      unit, r, R, pds, anchors, noise)
    mode = observe or scenario.spec.locate.observe
    observed = setup.problem.observed if mode == "all" else scatter_links(scenario, setup, np.zeros((1, net.n_links)))[1]
    alpha = pose_gains(model, r, R)
    if not observed.any():
        raise ScenarioError(scenario.source, f"units[{j}]", f"unit {unit!r} has no ceiling link to locate it from")
    sigma = float(np.asarray(noise.sigma_w(alpha[observed][None]))[0, 0])
    problem = PoseProblem(model, observed, sigma, scenario.room, height_m=float(r[2]))
    return PoseSetup(problem, unit, r, R, pds, anchors, noise)


def draw_pose_measurements(setup: PoseSetup, *, seed: int, trials: int, epoch: int = 0) -> np.ndarray:
    """(trials, pds, leds) W noisy RSS of the observed pairs at the true pose (0 elsewhere)."""
    p = setup.problem
    pd_of, led_of = np.nonzero(p.observed)
    alpha = pose_gains(p.model, setup.r_true, setup.R_true)[pd_of, led_of]
    rngs = link_streams(seed, epoch, setup.pd_index[pd_of], setup.emitter_index[led_of])
    out = np.zeros((trials, *p.observed.shape))
    out[:, pd_of, led_of] = setup.noise.sample(np.broadcast_to(alpha, (trials, len(alpha))).copy(), rngs)
    return out
