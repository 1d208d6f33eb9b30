import json

import numpy as np

from coordinator.cli.main import main
from coordinator.run.runner import ESTIMATORS, RunSpec, run_local
from coordinator.scenario.model import load_scenario


def test_csgp_ml_is_registered_and_shares_the_measurements_of_csgp(repo_root):
    assert "csgp-ml" in ESTIMATORS
    scenario = load_scenario(repo_root / "scenarios" / "keskin2018.toml")
    ml = run_local(scenario, RunSpec(algorithm="csgp-ml", trials=4, seed=9))
    csgp = run_local(scenario, RunSpec(algorithm="csgp", trials=4, seed=9))
    np.testing.assert_allclose(ml.result.extras["csgp_x"], csgp.result.x, rtol=0, atol=0)
    assert ml.result.history.shape[0] == len(ml.result.residuals) + 1


def test_vlpnet_run_accepts_csgp_ml(repo_root, tmp_path):
    assert main(["run", "--algorithm", "csgp-ml", "--trials", "3", "--out", str(tmp_path), "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["algorithm"] == "csgp-ml" and summary["trials"] == 3


def test_scenario_accepts_csgp_ml_as_its_algorithm(repo_root):
    scenario = load_scenario(repo_root / "scenarios" / "keskin2018.toml").with_overrides({"algorithm.name": "csgp-ml"})
    assert run_local(scenario, RunSpec(trials=2)).algorithm == "csgp-ml"
