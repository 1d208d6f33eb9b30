"""One set of checks over every registered pose estimator: the shared interface of PoseEstimator."""

from dataclasses import fields, is_dataclass, replace

import numpy as np
import pytest

from anchors.estimators.base import EstimateResult, PoseProblem, Status
from anchors.estimators.registry import ESTIMATES_ORIENTATION, POINTING_MODEL, POSE_ESTIMATORS
from channel.pose.receiver import pose_gains, rotation_errors

# noiseless tolerance (m, rad): exact for the deterministic solvers; the DLT with centroid ceiling
# points is coarse even without noise (0.35-2.6 m, the DLT of Shen, Li, Steendam 2020, Sec. IV); the searches reach their
# resolution within the default budget; the grid its cell (0.45 x 0.45 x 0.8 m, 20 directions).
TOLERANCE = {
    "spo-dlt": (0.6, np.radians(10)),
    "spo-gn": (1e-6, 1e-6),
    "spo-ipm": (1e-6, 1e-6),
    "spo-baseline": (1e-6, 1e-6),
    "newton": (1e-6, 1e-6),
    "trilateration": (1e-6, 1e-6),
    "pass": (0.1, 0.1),
    "pso": (0.1, 0.1),
    "sa": (0.5, 0.4),
    "grid": (0.8, 0.5),
}


def _case(name, shen_setup, zhou_setup):
    """(problem, r_true, R_true): the paper's receiver; R = I for the position-only estimators."""
    setup = zhou_setup if name in POINTING_MODEL or name in ("newton", "trilateration") else shen_setup
    R = setup.R_true if name in ESTIMATES_ORIENTATION else np.eye(3)
    return setup.problem, setup.r_true, R


@pytest.fixture(params=sorted(POSE_ESTIMATORS))
def name(request):
    return request.param


def test_estimator_builds_from_defaults(name):
    est = POSE_ESTIMATORS[name]()
    assert repr(est).startswith(type(est).__name__)


def test_estimator_recovers_noiseless_truth(name, shen_setup, zhou_setup):
    problem, r, R = _case(name, shen_setup, zhou_setup)
    y = pose_gains(problem.model, r, R)[None] * problem.observed
    res = POSE_ESTIMATORS[name]().estimate(y, problem, rng=np.random.default_rng(3))
    assert isinstance(res, EstimateResult)
    pos_tol, rot_tol = TOLERANCE[name]
    assert np.linalg.norm(res.x[0, 0] - r) < pos_tol
    if name in POINTING_MODEL:  # one PD: only the pointing axis is observable
        assert np.linalg.norm(res.extras["pointing"][0] - R[:, 2]) < rot_tol
    else:
        assert rotation_errors(R, res.extras["rotation"])[0] < rot_tol
    assert res.status[0] != Status.DEGENERATE


def test_estimator_gives_same_result_for_same_seed(name, shen_setup, zhou_setup):
    problem, r, R = _case(name, shen_setup, zhou_setup)
    noise = np.random.default_rng(5).normal(scale=problem.sigma_w, size=(2, *problem.observed.shape))
    y = (pose_gains(problem.model, r, R) + noise) * problem.observed
    a = POSE_ESTIMATORS[name]().estimate(y, problem, rng=np.random.default_rng(9))
    b = POSE_ESTIMATORS[name]().estimate(y, problem, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.extras["rotation"], b.extras["rotation"])
    assert np.all(np.isfinite(a.x)) and np.all(np.isfinite(a.cost))


@pytest.mark.parametrize("bad", ["shape", "ndim", "nan", "empty"])
def test_estimator_rejects_bad_measurements(name, bad, shen_setup, zhou_setup):
    problem, r, R = _case(name, shen_setup, zhou_setup)
    y = pose_gains(problem.model, r, R)[None] * problem.observed
    bad_y = {"shape": y[:, :, :-1], "ndim": y[0], "nan": np.where(problem.observed, np.nan, 0.0)[None],
             "empty": y[:0]}[bad]
    with pytest.raises(ValueError, match="measurements"):
        POSE_ESTIMATORS[name]().estimate(bad_y, problem, rng=np.random.default_rng(0))


def test_estimator_rejects_a_problem_that_is_not_a_pose_problem(name, shen_setup):
    y = np.zeros((1, *shen_setup.problem.observed.shape))
    with pytest.raises(TypeError, match="PoseProblem"):
        POSE_ESTIMATORS[name]().estimate(y, {"model": None}, rng=np.random.default_rng(0))


def test_pose_problem_rejects_a_mask_of_the_wrong_shape(shen_setup):
    with pytest.raises(ValueError, match="observed"):
        replace(shen_setup.problem, observed=np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="sigma_w"):
        PoseProblem(shen_setup.problem.model, shen_setup.problem.observed, float("nan"), np.ones(3))


def test_estimator_declares_a_constraint_for_every_parameter(name):
    cls = POSE_ESTIMATORS[name]
    est = cls()
    assert is_dataclass(est) and est.__dataclass_params__.frozen
    declared = cls.parameter_constraints()
    assert set(declared) == {f.name for f in fields(cls)}
    assert all(f.kw_only for f in fields(cls))
    numeric = [f.name for f in fields(cls) if isinstance(getattr(est, f.name), int | float | tuple)
               and not isinstance(getattr(est, f.name), bool)]
    assert all(declared[k].accepts(getattr(est, k)) for k in numeric)  # the defaults are in range


def test_estimator_rejects_bad_parameters(name):
    # every declared parameter, numeric or not: Trilateration and SpoDlt have only record_history
    for param, constraint in POSE_ESTIMATORS[name].parameter_constraints().items():
        with pytest.raises(ValueError, match=param):
            POSE_ESTIMATORS[name](**{param: constraint.invalid()})
    numeric = [k for k, v in vars(POSE_ESTIMATORS[name]()).items() if isinstance(v, int | float) and not isinstance(v, bool)]
    for param in numeric:  # every numeric parameter of every estimator is >= 0
        with pytest.raises(ValueError, match=param):
            POSE_ESTIMATORS[name](**{param: -1})
