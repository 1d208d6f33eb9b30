"""Liveness at scale: with the default lease and keep-alives, 200 agents beside two CPU-bound
processes are never declared lost, and every one of them reports."""

import subprocess
import sys

import pytest

from coordinator.distributed.launch import LaunchOptions, run_distributed
from coordinator.distributed.outputs import health_record
from coordinator.scenario.grid import grid_scenario
from coordinator.scenario.model import scenario_from_dict


@pytest.mark.slow
def test_200_agents_beside_two_cpu_hogs_all_report_and_none_is_lost():
    sc = scenario_from_dict(grid_scenario(200, k=5, schedule="synchronous", max_iterations=40), source="grid-200")
    assert sc.spec.comms.lease_ms == 2500  # the default under test
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        dist = run_distributed(sc, options=LaunchOptions(timeout_s=1800, ready_timeout_s=600))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert dist.stop_reason in ("converged", "max_iterations") and not dist.errors
    health = health_record(dist.units, converged=False)
    assert health["lost"] == [] and health["never_reported"] == [] and health["stayed_up"] == 200
