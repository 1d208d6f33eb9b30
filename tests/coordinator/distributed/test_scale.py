"""The distributed runtime at scale: 200 agents over Zenoh make the local engine's estimates, bit
for bit over the whole history, as tasks of one process and spread over two worker processes
(csgp-ml's first refinement round searches the room for every unit: its 200-unit runs are slow;
tests/coordinator/distributed/test_launch.py runs it on 20 units in CI)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coordinator.distributed.launch import LaunchOptions, run_distributed
from coordinator.run.runner import run_local
from coordinator.scenario.grid import grid_scenario
from coordinator.scenario.model import load_scenario, scenario_from_dict
from coordinator.scenario.shipped import DEFAULT_SCENARIO

ROUNDS = 25


def _grid(units: int, algorithm: str, seed: int = 1, schedule: str = "synchronous"):
    data = grid_scenario(units, k=5, seed=seed, schedule=schedule, max_iterations=ROUNDS)
    data["algorithm"]["name"] = algorithm
    data["comms"] = {"lease_ms": 10_000}  # no fault is injected: a loaded CI machine must not lose a unit
    return scenario_from_dict(data, source=f"grid-{units}-seed{seed}")


def _assert_equals_local(dist, sc) -> None:
    local = run_local(sc)
    assert dist.stop_reason == "max_iterations" and not dist.errors
    assert dist.outcome.result.history.shape == local.result.history.shape
    assert_allclose(dist.outcome.result.history, local.result.history, rtol=0, atol=1e-9)
    assert all(u["reported"] for u in dist.units.values()), "every agent sent its counters"


@pytest.mark.parametrize("algorithm", ["ccgp", pytest.param("csgp", marks=pytest.mark.slow),
                                       pytest.param("csgp-ml", marks=pytest.mark.slow)])
def test_200_agents_as_tasks_equal_the_local_engine(algorithm):
    sc = _grid(200, algorithm)
    _assert_equals_local(run_distributed(sc, options=LaunchOptions(timeout_s=600, ready_timeout_s=300)), sc)


@pytest.mark.parametrize("algorithm", ["csgp", pytest.param("ccgp", marks=pytest.mark.slow),
                                       pytest.param("csgp-ml", marks=pytest.mark.slow)])
def test_200_agents_on_two_worker_processes_equal_the_local_engine(algorithm):
    sc = _grid(200, algorithm, seed=2)
    dist = run_distributed(sc, options=LaunchOptions(workers=2, timeout_s=600, ready_timeout_s=300))
    assert dist.mode == "workers:2"
    _assert_equals_local(dist, sc)


def test_worker_processes_follow_the_sequential_schedule_of_the_local_engine():
    sc = _grid(20, "csgp", seed=3, schedule="sequential")
    _assert_equals_local(run_distributed(sc, options=LaunchOptions(workers=2, timeout_s=300)), sc)


def test_a_killed_agent_in_a_worker_is_lost_and_rejoins_after_its_restart():
    sc = load_scenario(DEFAULT_SCENARIO)
    raw = {**sc.raw, "algorithm": {**sc.raw["algorithm"], "schedule": "synchronous"},
           "faults": [{"unit": "V2", "kind": "crash", "at_iteration": 20, "restart_after_s": 0.5}]}
    sc = scenario_from_dict(raw, source=str(DEFAULT_SCENARIO))
    dist = run_distributed(sc, options=LaunchOptions(workers=2, timeout_s=300))
    v2 = dist.units["V2"]
    assert dist.stop_reason == "converged" and not dist.errors
    assert v2["starts"] == 2 and len(v2["lost"]) == 1 and len(v2["rejoined"]) == 1 and v2["downtime_s"] > 0.4
    clean = run_local(scenario_from_dict({**raw, "faults": []}, source=str(DEFAULT_SCENARIO)))
    assert np.all(np.abs(dist.outcome.errors - clean.errors) < 0.1)


def test_worker_count_and_one_process_per_node_exclude_each_other():
    with pytest.raises(ValueError, match="not both"):
        LaunchOptions(processes=True, workers=2)
    with pytest.raises(ValueError, match="workers must be >= 0"):
        LaunchOptions(workers=-1)


def test_cli_processes_k_runs_the_agents_on_k_workers(tmp_path):
    import json

    from coordinator.cli.main import main

    code = main(["run", "--engine", "zenoh", "--processes", "2", "--quiet", "--out", str(tmp_path),
                 "--set", 'algorithm.schedule="synchronous"'])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert code == 0 and summary["runtime"]["mode"] == "workers:2" and summary["complete"]


def test_cli_processes_rejects_a_negative_count(capsys):
    from coordinator.cli.main import main

    assert main(["run", "--engine", "zenoh", "--processes", "-3", "--quiet"]) == 2
    assert "--processes K needs K >= 1" in capsys.readouterr().err


def test_a_node_failure_is_described_by_the_error_inside_its_task_group():
    from coordinator.distributed.workers import describe_failure

    group = ExceptionGroup("unhandled errors in a TaskGroup", [ValueError("bad spec")])
    assert describe_failure(group) == "ValueError: bad spec"
    assert describe_failure(KeyError("V7")) == "KeyError: 'V7'"
