"""Cooperative runs that start from single-receiver pose estimates ([algorithm] init)."""

import numpy as np
import pytest

from coordinator.run.runner import RunSpec, run_local
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import load_scenario


def test_pass_start_lands_near_the_truth(repo_root):
    sc = load_scenario(repo_root / "scenarios" / "zhou2018.toml").with_overrides({"algorithm.init": "pass",
                                                                                   "algorithm.max_iterations": 2})
    out = run_local(sc, RunSpec(trials=2, record_history=False))
    assert np.all(np.linalg.norm(out.init[:, 0] - sc.truth[0], axis=-1) < 0.5)


@pytest.mark.parametrize("init", ["rss-ml", "spo"])
def test_pose_starts_are_finite_in_the_thesis_network(repo_root, init):
    sc = load_scenario(repo_root / "scenarios" / "keskin2018.toml").with_overrides(
        {"algorithm.init": init, "algorithm.max_iterations": 2, "scenario.dimension": 3})
    out = run_local(sc, RunSpec(trials=1, record_history=False))
    assert out.init.shape == (1, len(sc.unit_ids), 3) and np.all(np.isfinite(out.init))


def test_rss_ml_start_is_exact_without_noise(repo_root):
    from coordinator.run.pose_init import pose_initial
    from channel.links import link_gains

    sc = load_scenario(repo_root / "scenarios" / "zhou2018.toml")
    alpha = link_gains(sc.network(), sc.truth)[None]
    z0 = pose_initial(sc, alpha, "rss-ml")
    assert np.allclose(z0[0], sc.truth, atol=1e-6)


def test_pass_start_on_a_pd_array_is_a_scenario_error(repo_root):
    sc = load_scenario(repo_root / "scenarios" / "keskin2018.toml").with_overrides({"algorithm.init": "pass"})
    with pytest.raises(ScenarioError, match="algorithm.init"):
        run_local(sc, RunSpec(trials=1, record_history=False))
