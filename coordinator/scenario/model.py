"""Scenario files: the TOML format (DESIGN.md "Scenario files") loaded into a validated ``Scenario``.

Validation runs in two passes. The pydantic models check the shape of each section (known keys,
strict types: no strings or booleans for numbers, no NaN or infinity, ranges). The cross checks
then look at the scenario as a whole: unique ids, positions inside the room, ``hears`` entries
that name existing emitters and that can carry light at the true positions.

Every failure is a ``ScenarioError`` with one line "<file>: <field>: <problem>". Fields are dotted
paths with 0-based indices into the arrays of tables, as the file is read top to bottom:
``units[1].pds[0].normal``, ``anchors[2].power_w``, ``noise.sigma_w``. A TOML syntax error names
its place as ``line 3, column 7``; a file that cannot be read names ``<file>``.

Overrides (``Scenario.with_overrides``, used by sweeps) use a different, id-based key syntax,
since a sweep targets things by name: ``anchors.*.power_w``, ``units.V1.leds.led1.power_w``,
``noise.sigma_w``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import os
import re
import tomllib
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    model_validator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
)

from channel.links import links_in_fov, links_in_view
from channel.network import Network
from channel.noise import (
    CALIBRATED_BANDWIDTH_HZ,
    NOISE_MODELS,
    MismatchNoise,
    NoiseModel,
    OutlierNoise,
    ShotThermalNoise,
    SnrNoise,
)
from scipy.spatial.transform import Rotation

__all__ = [
    "ScenarioError",
    "Scenario",
    "load_scenario",
    "noise_model_fields",
    "scenario_from_dict",
    "ScenarioSpec",
    "ScenarioSection",
    "GaussianNoiseSpec",
    "ExponentialNoiseSpec",
    "ShotThermalNoiseSpec",
    "OutlierNoiseSpec",
    "MismatchNoiseSpec",
    "AlgorithmSpec",
    "AnchorSpec",
    "UnitSpec",
    "PdSpec",
    "LedSpec",
    "CommsSpec",
    "FaultSpec",
    "SnrNoiseSpec",
    "OrientationSpec",
    "LocateSpec",
]

DEFAULT_SIGMA_W = 1.336e-8  # W, calibrated against the thesis (spec/seed004_ch5.md §6)


class ScenarioError(ValueError):
    """A scenario that cannot be used; ``str()`` is one line "<source>: <field>: <problem>".

    The CLI turns it into exit code 2 (DESIGN.md "CLI contract").
    """

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        super().__init__(f"{source}: {field}: {problem}")


# --- schema ----------------------------------------------------------------------------------


def _normalised(v: list[float]) -> list[float]:
    norm = math.sqrt(sum(c * c for c in v))
    if norm == 0.0:
        raise ValueError("must be a non-zero vector")
    return [c / norm for c in v]


_Id = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]+$")]
_Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
_Normal = Annotated[_Vec3, AfterValidator(_normalised)]
_Positive = Annotated[float, Field(gt=0)]
_Fov = Annotated[float, Field(gt=0, le=90)]
_Unit = Annotated[float, Field(gt=0, lt=1)]


def _two_or_three(d: int) -> int:
    if d not in (2, 3):
        raise ValueError(f"must be 2 or 3, got {d}")
    return d


class _Model(BaseModel):
    """Shared settings: unknown keys are errors, types are strict, numbers are finite."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class ScenarioSection(_Model):
    """[scenario]: name, seed, dimension (2: heights known, 3: full 3-D) and room size (m)."""

    name: str
    seed: Annotated[int, Field(ge=0)]
    dimension: Annotated[int, AfterValidator(_two_or_three)]
    room: Annotated[list[_Positive], Field(min_length=3, max_length=3)]


class GaussianNoiseSpec(_Model):
    """[noise] model = "gaussian": additive N(0, sigma_w^2), sigma_w in W."""

    model: Literal["gaussian"] = "gaussian"
    sigma_w: _Positive


class ExponentialNoiseSpec(_Model):
    """[noise] model = "exponential": subtractive Exp noise with mean sigma_w (W)."""

    model: Literal["exponential"]
    sigma_w: _Positive


class ShotThermalNoiseSpec(_Model):
    """[noise] model = "shot-thermal": Komine-Nakagawa shot plus thermal noise (spec §6), SI units.

    Defaults are the usual Komine values, except the bandwidth: [choice] 56.67 kHz makes the
    background shot noise equal the thesis's calibrated sigma_w = 1.336e-8 W (100 MHz would give
    6.8e-7 W). The std in W is sigma_I / responsivity_a_per_w.
    """

    model: Literal["shot-thermal"]
    responsivity_a_per_w: _Positive = 0.54
    background_current_a: Annotated[float, Field(ge=0)] = 5.1e-3
    i2: _Positive = 0.562
    i3: _Positive = 0.0868
    temperature_k: _Positive = 295.0
    open_loop_gain: _Positive = 10.0
    capacitance_f_per_m2: _Positive = 1.12e-6
    channel_noise_factor: _Positive = 1.5
    transconductance_s: _Positive = 0.03
    bandwidth_hz: _Positive = CALIBRATED_BANDWIDTH_HZ
    area_m2: _Positive = 1e-4


class OutlierNoiseSpec(_Model):
    """[noise] model = "outliers": Gaussian sigma_w (W) plus, on a random ``fraction`` of the links
    of each trial, a positive NLOS bias with mean ``bias_w`` (W) drawn from ``bias``."""

    model: Literal["outliers"]
    sigma_w: _Positive = DEFAULT_SIGMA_W
    fraction: Annotated[float, Field(ge=0, le=1)] = 0.1
    bias_w: _Positive = 1e-7
    bias: Literal["exponential", "uniform", "constant"] = "exponential"


class MismatchNoiseSpec(_Model):
    """[noise] model = "mismatch": the medium's transmit powers and Lambertian orders are off from
    the nominal ones by up to (random) or exactly (fixed) the given fractions; ``base`` noise with
    ``sigma_w`` (W) is added on top."""

    model: Literal["mismatch"]
    base: Literal["gaussian", "exponential"] = "gaussian"
    sigma_w: _Positive = DEFAULT_SIGMA_W
    power_fraction: Annotated[float, Field(gt=-1, lt=1)] = 0.1
    order_fraction: Annotated[float, Field(gt=-1, lt=1)] = 0.0
    perturbation: Literal["random", "fixed"] = "random"


class SnrNoiseSpec(_Model):
    """[noise] model = "snr": Gaussian noise set by an SNR (dB); nominal with ``reference_w``
    (seed 001: reference_w = A_R P_t R_p / (2 pi)), else relative to the mean received power (seed 002)."""

    model: Literal["snr"]
    snr_db: float
    reference_w: _Positive | None = None


_NOISE_SPECS: dict[str, type[_Model]] = {
    "gaussian": GaussianNoiseSpec,
    "exponential": ExponentialNoiseSpec,
    "shot-thermal": ShotThermalNoiseSpec,
    "outliers": OutlierNoiseSpec,
    "mismatch": MismatchNoiseSpec,
    "snr": SnrNoiseSpec,
}


def _noise_tag(v: Any) -> str | None:
    if isinstance(v, dict):
        return v.get("model", "gaussian")
    return getattr(v, "model", None)


_NoiseSpec = Annotated[
    Annotated[GaussianNoiseSpec, Tag("gaussian")]
    | Annotated[ExponentialNoiseSpec, Tag("exponential")]
    | Annotated[ShotThermalNoiseSpec, Tag("shot-thermal")]
    | Annotated[OutlierNoiseSpec, Tag("outliers")]
    | Annotated[MismatchNoiseSpec, Tag("mismatch")]
    | Annotated[SnrNoiseSpec, Tag("snr")],
    Discriminator(_noise_tag),
]


class AlgorithmSpec(_Model):
    """[algorithm]: the estimator and its parameters (thesis values by default, spec §4-§5)."""

    name: Literal["csgp", "ccgp", "mle", "csgp-ml"] = "csgp"
    cooperative: bool = True
    max_iterations: Annotated[int, Field(ge=1)] = 1000
    lambda0: _Positive = 1.0
    xi: _Unit = 0.5
    beta: _Unit = 1e-3
    delta: Annotated[float, Field(ge=0)] = 1e-10  # m^2, stop when sum_j ||x_j^(n+1) - x_j^(n)||^2 < delta (0: run to the cap)
    schedule: Literal["sequential", "synchronous", "asynchronous"] = "sequential"
    epsilon: _Positive = 1e-9  # the epsilon of eqs. 5.36/5.39
    init: Literal["closest-led", "strongest-led", "rss-ml", "spo", "pass"] = "closest-led"
    mle_starts: Annotated[int, Field(ge=1)] = 100


class AnchorSpec(_Model):
    """[[anchors]]: a fixed LED (world position in m, normal normalised on load)."""

    id: _Id
    position: _Vec3
    normal: _Normal
    power_w: _Positive
    lambertian_order: _Positive = 1.0
    fov_deg: _Fov = 90.0


class PdSpec(_Model):
    """[[units.pds]]: a photodiode at offset a_{j,k} (m) from its unit; ``hears`` lists its links."""

    id: _Id | None = None
    offset: _Vec3 = [0.0, 0.0, 0.0]
    normal: _Normal
    area_m2: _Positive
    fov_deg: _Fov = 90.0
    hears: list[str] | None = None


class LedSpec(_Model):
    """[[units.leds]]: an LED at offset b_{j,l} (m) from its unit."""

    id: _Id
    offset: _Vec3 = [0.0, 0.0, 0.0]
    normal: _Normal
    power_w: _Positive
    lambertian_order: _Positive = 1.0
    fov_deg: _Fov = 90.0


class OrientationSpec(_Model):
    """units.orientation: the unit's true rotation body -> world (x_world = x + R x_body), given as
    exactly one of ``rotvec_deg`` (axis * angle), ``euler_deg`` (with ``euler_seq``, scipy's
    convention: lower case extrinsic, upper case intrinsic) or ``quaternion`` ([x, y, z, w], unit).
    With an orientation the unit's PD and LED offsets and normals are in the body frame, and the
    orientation is unknown to the unit unless ``known = true`` (seeds 001/002)."""

    rotvec_deg: _Vec3 | None = None
    euler_deg: _Vec3 | None = None
    euler_seq: Annotated[str, Field(pattern=r"^([xyz]{3}|[XYZ]{3})$")] = "xyz"
    quaternion: Annotated[list[float], Field(min_length=4, max_length=4)] | None = None
    known: bool = False

    @model_validator(mode="after")
    def _one_rotation(self) -> "OrientationSpec":
        given = [k for k in ("rotvec_deg", "euler_deg", "quaternion") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of rotvec_deg, euler_deg, quaternion (got {len(given)})")
        if self.quaternion is not None and abs(math.sqrt(sum(c * c for c in self.quaternion)) - 1.0) > 1e-6:
            norm = math.sqrt(sum(c * c for c in self.quaternion))
            raise ValueError(f"quaternion must have norm 1, got {norm:.6g}")
        return self

    def rotation(self) -> Rotation:
        """The rotation as a scipy ``Rotation``."""
        if self.quaternion is not None:
            return Rotation.from_quat(self.quaternion)
        if self.rotvec_deg is not None:
            return Rotation.from_rotvec(self.rotvec_deg, degrees=True)
        return Rotation.from_euler(self.euler_seq, self.euler_deg, degrees=True)


class UnitSpec(_Model):
    """[[units]]: a VLC unit at its true position (m), with its PDs and LEDs."""

    id: _Id
    position: _Vec3
    pds: Annotated[list[PdSpec], Field(min_length=1)]
    leds: list[LedSpec] = []
    orientation: OrientationSpec | None = None

    def to_world(self, vectors: list[float]) -> list[float]:
        """A body-frame offset or normal in the world frame (unchanged without an orientation)."""
        return vectors if self.orientation is None else self.orientation.rotation().apply(vectors).tolist()

    def pd_ids(self) -> list[str]:
        """PD ids, "pd1", "pd2", ... (1-based) where the file gives none."""
        return [pd.id or f"pd{k}" for k, pd in enumerate(self.pds, start=1)]


class CommsSpec(_Model):
    """[comms]: impairments of the estimate messages between agents, applied on receipt (seeded),
    and the runtime's timing knobs (distributed engine only)."""

    loss: Annotated[float, Field(ge=0, lt=1)] = 0.0  # probability that a received estimate is dropped
    delay_ms: Annotated[float, Field(ge=0, le=10_000)] = 0.0  # fixed delivery delay
    jitter_ms: Annotated[float, Field(ge=0, le=10_000)] = 0.0  # extra delay, uniform in [0, jitter_ms]
    duplicate: Annotated[float, Field(ge=0, lt=1)] = 0.0  # probability that a message arrives twice
    reorder: bool = False  # false: jittered messages from one sender still arrive in order
    staleness_s: Annotated[float, Field(ge=0)] = 2.0  # keep a lost neighbour's estimate this long
    resend_ms: Annotated[float, Field(gt=0)] = 20.0  # re-publish the latest estimate while waiting
    period_ms: Annotated[float, Field(ge=0)] = 1.0  # asynchronous schedule: pause between updates
    compute_jitter_ms: Annotated[float, Field(ge=0)] = 0.0  # asynchronous: extra random pause
    lease_ms: Annotated[int, Field(ge=500, le=60_000)] = 2000  # Zenoh lease: a freeze shows in ~lease


class FaultSpec(_Model):
    """[[faults]]: unit ``unit`` crashes (killed) or freezes (stops, silent) when it has published
    iteration ``at_iteration``; with ``restart_after_s`` it is restarted and rejoins."""

    unit: _Id
    kind: Literal["crash", "freeze"]
    at_iteration: Annotated[int, Field(ge=0)]
    restart_after_s: Annotated[float, Field(ge=0)] | None = None


POSE_ESTIMATOR_NAMES = ("spo-dlt", "spo-gn", "spo-ipm", "spo-baseline", "pass", "pso", "sa", "grid", "newton",
                        "trilateration")


class LocateSpec(_Model):
    """[locate]: single-receiver pose estimation from the anchors alone (``vlpnet locate``).

    ``unit``: the receiver (default: the first unit with an orientation, else the first unit).
    ``observe``: "links" measures the unit's ceiling links of the scenario (``hears`` or FOV);
    "all" measures every anchor-PD pair, lit or not (seed 001 eq. 7).
    """

    unit: _Id | None = None
    estimator: Literal[POSE_ESTIMATOR_NAMES] = "spo-ipm"
    observe: Literal["links", "all"] = "links"


class ScenarioSpec(_Model):
    """A whole scenario file, section by section."""

    scenario: ScenarioSection
    noise: _NoiseSpec = GaussianNoiseSpec(sigma_w=DEFAULT_SIGMA_W)
    algorithm: AlgorithmSpec = AlgorithmSpec()
    locate: LocateSpec = LocateSpec()
    anchors: Annotated[list[AnchorSpec], Field(min_length=1)]
    units: Annotated[list[UnitSpec], Field(min_length=1)]
    comms: CommsSpec = CommsSpec()
    faults: list[FaultSpec] = []


# The model behind each place in the file, keyed by the field names on the way there (list
# indices dropped, the noise model's name standing for its table). Used for "did you mean" hints
# and to check override keys.
_MODELS: dict[tuple[str, ...], type[_Model]] = {
    (): ScenarioSpec,
    ("scenario",): ScenarioSection,
    ("algorithm",): AlgorithmSpec,
    ("locate",): LocateSpec,
    **{("noise", tag): cls for tag, cls in _NOISE_SPECS.items()},
    ("anchors",): AnchorSpec,
    ("units",): UnitSpec,
    ("units", "pds"): PdSpec,
    ("units", "leds"): LedSpec,
    ("units", "orientation"): OrientationSpec,
    ("comms",): CommsSpec,
    ("faults",): FaultSpec,
}
_ARRAYS = {("anchors",), ("units",), ("units", "pds"), ("units", "leds"), ("faults",)}
_SECTION_DEFAULTS = {"noise": {"model": "gaussian", "sigma_w": DEFAULT_SIGMA_W}, "algorithm": {}, "comms": {}, "locate": {}}


# --- pydantic errors -> ScenarioError --------------------------------------------------------


def _field_path(loc: tuple[str | int, ...]) -> str:
    """("units", 1, "pds", 0, "normal") -> "units[1].pds[0].normal"; noise tags are dropped."""
    out = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif i == 1 and loc[0] == "noise" and part in _NOISE_SPECS:
            continue
        else:
            out += f".{part}" if out else str(part)
    return out or "<file>"


def _kind(value: Any) -> str:
    """The TOML name of a value's type, for "expected X, got Y"."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


_EXPECTED = {
    "float_type": "a number",
    "int_type": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "list_type": "a list",
    "model_type": "a table",
    "model_attributes_type": "a table",
    "dict_type": "a table",
}


def _names(loc: tuple[str | int, ...]) -> tuple[str, ...]:
    return tuple(p for p in loc if isinstance(p, str))


def _problem(err: Mapping[str, Any]) -> str:
    """A short plain-English problem for one pydantic error."""
    kind, loc, value, ctx = err["type"], err["loc"], err.get("input"), err.get("ctx") or {}
    if kind == "missing":
        names = _names(loc)
        if names in _MODELS:
            brackets = "[[{}]]" if names in _ARRAYS else "[{}]"
            return "missing required section " + brackets.format(".".join(names))
        return "missing required key"
    if kind == "extra_forbidden":
        model = _MODELS.get(_names(loc)[:-1])
        hint = difflib.get_close_matches(str(loc[-1]), list(model.model_fields), n=1) if model else []
        return "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "")
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {_kind(value)}"
    if kind == "finite_number":
        return f"must be a finite number, got {value}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        return f"must be {op} {next(iter(ctx.values())):g}, got {value}"
    if kind in ("too_short", "too_long"):
        if kind == "too_short" and ctx["min_length"] == 1:
            return "must not be empty"
        return f"must be a list of 3 numbers, got {ctx['actual_length']}"
    if kind == "literal_error":
        return f"must be {ctx['expected']}, got {value!r}"
    if kind == "union_tag_invalid":
        return f"unknown noise model {ctx['tag']!r} (known: {ctx['expected_tags']})"
    if kind == "string_pattern_mismatch":
        return f"ids may only use letters, digits, '_' and '-', got {value!r}"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"][0].lower() + err["msg"][1:]


def _from_validation_error(exc: ValidationError, source: str) -> ScenarioError:
    """The first error, unknown keys first: a misspelt key also shows up as a missing one."""
    errors = exc.errors()
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    return ScenarioError(source, _field_path(err["loc"]), _problem(err))


# --- cross checks ----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Emitter:
    id: str
    unit: int  # -1 for an anchor
    offset: list[float]  # world position for an anchor
    normal: list[float]
    power_w: float
    order: float
    fov_deg: float


def _emitters(spec: ScenarioSpec) -> list[_Emitter]:
    """Anchors in file order, then every unit's LEDs ("V2.led1")."""
    out = [_Emitter(a.id, -1, a.position, a.normal, a.power_w, a.lambertian_order, a.fov_deg) for a in spec.anchors]
    for j, u in enumerate(spec.units):
        out += [
            _Emitter(f"{u.id}.{led.id}", j, u.to_world(led.offset), u.to_world(led.normal), led.power_w,
                     led.lambertian_order, led.fov_deg)
            for led in u.leds
        ]
    return out


def _pds(spec: ScenarioSpec) -> list[tuple[int, str, PdSpec]]:
    """(unit index, PD id, PD) for every PD, units in order; offsets and normals in the world frame."""
    return [
        (j, pid, pd.model_copy(update={"offset": u.to_world(pd.offset), "normal": u.to_world(pd.normal)}))
        for j, u in enumerate(spec.units)
        for pid, pd in zip(u.pd_ids(), u.pds)
    ]


def _network(spec: ScenarioSpec, links: list[tuple[int, int]]) -> Network:
    """The hardware of ``spec`` with the given (pd index, emitter index) links."""
    em, pds = _emitters(spec), _pds(spec)
    return Network(
        unit_ids=tuple(u.id for u in spec.units),
        emitter_ids=tuple(e.id for e in em),
        emitter_unit=np.array([e.unit for e in em]),
        emitter_offset=np.array([e.offset for e in em]),
        emitter_normal=np.array([e.normal for e in em]),
        emitter_power_w=np.array([e.power_w for e in em]),
        emitter_order=np.array([e.order for e in em]),
        pd_unit=np.array([j for j, _, _ in pds]),
        pd_offset=np.array([pd.offset for _, _, pd in pds]),
        pd_normal=np.array([pd.normal for _, _, pd in pds]),
        pd_area_m2=np.array([pd.area_m2 for _, _, pd in pds]),
        link_pd=np.array([p for p, _ in links], dtype=np.intp),
        link_emitter=np.array([e for _, e in links], dtype=np.intp),
        pd_ids=tuple(pid for _, pid, _ in pds),
    )


def _truth(spec: ScenarioSpec) -> np.ndarray:
    return np.array([u.position for u in spec.units], dtype=float)


def _check_unique(ids: list[tuple[str, str]], what: str, source: str) -> None:
    """``ids`` holds (field path, id) pairs; the second use of an id is the error."""
    seen: dict[str, str] = {}
    for field, id_ in ids:
        if id_ in seen:
            raise ScenarioError(source, field, f"duplicate {what} id {id_!r} (first used at {seen[id_]})")
        seen[id_] = field


def _check_ids(spec: ScenarioSpec, source: str) -> None:
    anchors = [(f"anchors[{i}].id", a.id) for i, a in enumerate(spec.anchors)]
    units = [(f"units[{j}].id", u.id) for j, u in enumerate(spec.units)]
    _check_unique(anchors, "anchor", source)
    _check_unique(units, "unit", source)
    _check_unique(anchors + units, "anchor/unit", source)
    for j, u in enumerate(spec.units):
        _check_unique([(f"units[{j}].pds[{k}].id", pid) for k, pid in enumerate(u.pd_ids())], "PD", source)
        _check_unique([(f"units[{j}].leds[{n}].id", led.id) for n, led in enumerate(u.leds)], "LED", source)


def _check_faults(spec: ScenarioSpec, source: str) -> None:
    units = {u.id for u in spec.units}
    for i, fault in enumerate(spec.faults):
        if fault.unit not in units:
            raise ScenarioError(source, f"faults[{i}].unit", f"unknown unit {fault.unit!r}")


def _check_in_room(spec: ScenarioSpec, source: str) -> None:
    room = spec.scenario.room
    placed = [(f"anchors[{i}].position", a.position) for i, a in enumerate(spec.anchors)]
    placed += [(f"units[{j}].position", u.position) for j, u in enumerate(spec.units)]
    for field, pos in placed:
        for axis, (c, top) in enumerate(zip(pos, room)):
            if not 0.0 <= c <= top:
                raise ScenarioError(
                    source, field, f"{'xyz'[axis]} = {c} is outside the room [0, {top}] (scenario.room)"
                )


def _listed_links(spec: ScenarioSpec, source: str) -> dict[int, list[tuple[int, str]]]:
    """PD index -> [(emitter index, field path)] for every PD with ``hears``, checked by name."""
    index = {e.id: n for n, e in enumerate(_emitters(spec))}
    units = {u.id for u in spec.units}
    listed: dict[int, list[tuple[int, str]]] = {}
    p = 0
    for j, u in enumerate(spec.units):
        for k, pd in enumerate(u.pds):
            if pd.hears is not None:
                listed[p] = []
                for m, name in enumerate(pd.hears):
                    field = f"units[{j}].pds[{k}].hears[{m}]"
                    if name in units:
                        problem = f"{name!r} is a unit: name one of its LEDs, as '{name}.led1'"
                        raise ScenarioError(source, field, problem)
                    if name not in index:
                        known = ", ".join(list(index)[:8]) + (", ..." if len(index) > 8 else "")
                        raise ScenarioError(source, field, f"unknown emitter {name!r} (known: {known})")
                    if name.startswith(f"{u.id}."):
                        raise ScenarioError(source, field, f"a unit cannot hear its own LED {name!r}")
                    if name in pd.hears[:m]:
                        raise ScenarioError(source, field, f"{name!r} is listed twice")
                    listed[p].append((index[name], field))
            p += 1
    return listed


def _check_in_view(spec: ScenarioSpec, listed: dict[int, list[tuple[int, str]]], source: str) -> None:
    """Every listed link must carry light at the true positions (both ends face each other)."""
    links = [(p, e) for p, entries in listed.items() for e, _ in entries]
    fields = [field for entries in listed.values() for _, field in entries]
    net, x = _network(spec, links), _truth(spec)
    ok = links_in_view(net, x)
    if ok.all():
        return
    n = int(np.flatnonzero(~ok)[0])
    p, e = links[n]
    d = net.pd_positions(x)[p] - net.emitter_positions(x)[e]
    pd_away, led_away = d @ net.pd_normal[p] >= 0, d @ net.emitter_normal[e] <= 0
    if not d.any():
        why = "the PD and the LED are at the same point"
    elif pd_away and led_away:
        why = "the PD and the LED face away from each other"
    elif pd_away:
        why = "the PD faces away from the LED"
    else:
        why = "the LED faces away from the PD"
    rx = f"{net.unit_ids[net.pd_unit[p]]}.{net.pd_ids[p]}"
    raise ScenarioError(source, fields[n], f"{rx} cannot hear {net.emitter_ids[e]}: {why}")


def _links(spec: ScenarioSpec, listed: dict[int, list[tuple[int, str]]]) -> list[tuple[int, int]]:
    """All links, PDs in order: the ``hears`` order for listed PDs, FOV-derived otherwise."""
    em, pds = _emitters(spec), _pds(spec)
    free = [p for p in range(len(pds)) if p not in listed]
    candidates = [(p, e) for p in free for e in range(len(em))]
    cand = _network(spec, candidates)
    pd_fov = np.radians([pd.fov_deg for _, _, pd in pds])
    em_fov = np.radians([e.fov_deg for e in em])
    seen = links_in_fov(cand, _truth(spec), pd_fov, em_fov)
    by_pd: dict[int, list[int]] = {p: [] for p in free}
    for (p, e), s in zip(candidates, seen):
        if s:
            by_pd[p].append(e)
    links = []
    for p in range(len(pds)):
        heard = [e for e, _ in listed[p]] if p in listed else by_pd[p]
        links += [(p, e) for e in heard]
    return links


# --- the Scenario --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: the parsed sections (``spec``), the raw data and where it came from.

    Build it with ``load_scenario`` or ``scenario_from_dict``, not directly.
    """

    spec: ScenarioSpec
    raw: dict[str, Any] = dataclasses.field(repr=False)
    source: str
    _links: tuple[tuple[int, int], ...] = dataclasses.field(repr=False)

    @property
    def name(self) -> str:
        return self.spec.scenario.name

    @property
    def seed(self) -> int:
        return self.spec.scenario.seed

    @property
    def dimension(self) -> int:
        """2: heights known, estimate x, y; 3: estimate x, y, z."""
        return self.spec.scenario.dimension

    @property
    def algorithm(self) -> AlgorithmSpec:
        return self.spec.algorithm

    @property
    def room(self) -> np.ndarray:
        """(3,) m: the room is the box [0, room]."""
        return np.array(self.spec.scenario.room, dtype=float)

    @property
    def unit_ids(self) -> tuple[str, ...]:
        return tuple(u.id for u in self.spec.units)

    @property
    def truth(self) -> np.ndarray:
        """(units, 3) m true unit positions."""
        return _truth(self.spec)

    @property
    def heights(self) -> np.ndarray:
        """(units,) m true heights z (known to the units when dimension = 2)."""
        return self.truth[:, 2]

    def network(self) -> Network:
        """The network: anchors then unit LEDs as emitters, PDs by unit, links as in ``_links``."""
        return _network(self.spec, list(self._links))

    def noise_model(self) -> NoiseModel:
        """The channel noise model named in [noise]."""
        return _noise_model(self.spec.noise)

    def with_overrides(self, mapping: Mapping[str, object]) -> Scenario:
        """A new scenario with dotted keys set, e.g. {"anchors.*.power_w": 0.3, "scenario.seed": 2}.

        Keys: ``scenario|noise|algorithm.<field>``, ``anchors.<id|*>.<field>``,
        ``units.<id|*>.<field>`` and ``units.<id|*>.pds|leds.<id|*>.<field>``. PDs without an id
        are addressed as "pd1", "pd2", ... An unknown key raises ScenarioError naming it. The
        result is validated like a file; its errors name the file's fields, with the source
        "<file> (with overrides)" since the bad value is not in the file.
        """
        raw = copy.deepcopy(self.raw)
        for key, value in mapping.items():
            if isinstance(value, np.generic | np.ndarray):
                value = value.tolist()
            for table, field in _override_targets(raw, key, self.source):
                table[field] = copy.deepcopy(value)
        try:
            return scenario_from_dict(raw, source=self.source)
        except ScenarioError as exc:
            raise ScenarioError(f"{self.source} (with overrides)", exc.field, exc.problem) from None


def noise_model_fields(model: str) -> frozenset[str]:
    """The keys a [noise] table of ``model`` may hold (empty for an unknown model)."""
    spec = _NOISE_SPECS.get(model)
    return frozenset(spec.model_fields) if spec else frozenset()


def _noise_model(spec: _Model) -> NoiseModel:
    """The channel model of a validated [noise] section."""
    params = spec.model_dump(exclude={"model"})
    if isinstance(spec, ShotThermalNoiseSpec):
        return ShotThermalNoise(**params)
    if isinstance(spec, OutlierNoiseSpec):
        return OutlierNoise(params.pop("sigma_w"), **params)
    if isinstance(spec, MismatchNoiseSpec):
        base = NOISE_MODELS[params.pop("base")](params.pop("sigma_w"))
        return MismatchNoise(base, **params)
    if isinstance(spec, SnrNoiseSpec):
        return SnrNoise(spec.snr_db, spec.reference_w)
    return NOISE_MODELS[spec.model](spec.sigma_w)


_NOUNS = {"anchors": "anchor", "units": "unit", "pds": "PD", "leds": "LED"}


def _select(tables: list[dict[str, Any]], section: str, selector: str) -> list[dict[str, Any]]:
    """The entries of ``section`` (an array of tables) in each table whose id is ``selector`` or all for "*"."""
    out = []
    for t in tables:
        items = t.get(section, [])
        ids = [(it.get("id") or f"pd{k}") if section == "pds" else it.get("id") for k, it in enumerate(items, start=1)]
        out += [it for it, id_ in zip(items, ids) if selector in ("*", id_)]
    return out


def _override_targets(raw: dict[str, Any], key: str, source: str) -> list[tuple[dict[str, Any], str]]:
    """The (table, field) pairs that ``key`` sets in ``raw``, creating omitted sections."""

    def bad(problem: str) -> ScenarioError:
        return ScenarioError(source, key, f"unknown override key ({problem})")

    parts = key.split(".")
    head = parts[0]
    if head in ("scenario", "noise", "algorithm", "comms", "locate"):
        fields = {n for path, cls in _MODELS.items() if path[:1] == (head,) for n in cls.model_fields}
        if len(parts) != 2 or parts[1] not in fields:
            raise bad(f"[{head}] has no key {'.'.join(parts[1:])!r}")
        table = raw.setdefault(head, copy.deepcopy(_SECTION_DEFAULTS.get(head, {})))
        return [(table, parts[1])]
    if head == "anchors" and len(parts) == 3:
        path, steps = ("anchors",), [("anchors", parts[1])]
    elif head == "units" and len(parts) == 3:
        path, steps = ("units",), [("units", parts[1])]
    elif head == "units" and len(parts) == 5 and parts[2] in ("pds", "leds"):
        path, steps = ("units", parts[2]), [("units", parts[1]), (parts[2], parts[3])]
    else:
        raise bad(
            "expected scenario|noise|algorithm.<key>, anchors.<id|*>.<key>, units.<id|*>.<key> "
            "or units.<id|*>.pds|leds.<id|*>.<key>"
        )
    tables = [raw]
    for section, selector in steps:
        tables = _select(tables, section, selector)
        if not tables and selector != "*":
            raise bad(f"no {_NOUNS[section]} with id {selector!r}")
    field = parts[-1]
    if field not in _MODELS[path].model_fields:
        raise bad(f"{_NOUNS[path[-1]]}s have no key {field!r}")
    return [(t, field) for t in tables]


# --- loading ---------------------------------------------------------------------------------


def scenario_from_dict(data: dict[str, Any], source: str = "<dict>") -> Scenario:
    """Validate parsed TOML data (or any dict of the same shape) into a ``Scenario``."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "<file>", f"expected a table, got {_kind(data)}")
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as exc:
        raise _from_validation_error(exc, source) from None
    _check_ids(spec, source)
    _check_faults(spec, source)
    _check_in_room(spec, source)
    listed = _listed_links(spec, source)
    _check_in_view(spec, listed, source)
    return Scenario(spec=spec, raw=copy.deepcopy(data), source=source, _links=tuple(_links(spec, listed)))


_TOML_PLACE = re.compile(r"^(?P<msg>.*?)\s*\(at (?P<place>line \d+, column \d+|end of document)\)$")


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a TOML scenario file; every failure is a ``ScenarioError``."""
    source = os.fspath(path)
    try:
        with open(source, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(source, "<file>", "no such file") from None
    except IsADirectoryError:
        raise ScenarioError(source, "<file>", "is a directory, not a scenario file") from None
    except PermissionError:
        raise ScenarioError(source, "<file>", "permission denied") from None
    except UnicodeDecodeError:
        raise ScenarioError(source, "<file>", "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        m = _TOML_PLACE.match(str(exc))
        place, msg = (m["place"], m["msg"]) if m else ("<file>", str(exc))
        raise ScenarioError(source, place, f"TOML syntax error: {msg[0].lower() + msg[1:]}") from None
    return scenario_from_dict(data, source=source)
