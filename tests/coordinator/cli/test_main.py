"""The CLI contract of the README: `vlpnet run` and `vlpnet bound` on the thesis network."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coordinator.cli.main import main
from coordinator.run.recording import read_recording_summary
from coordinator.scenario.shipped import SCENARIOS_DIR

SUMMARY_KEYS = {"scenario", "seed", "algorithm", "cooperative", "engine", "units", "rmse_m", "crlb_rmse_m",
                "iterations", "converged", "residuals", "wall_s", "messages"}


def test_bound_json_reproduces_fig_5_3_at_300_mw(capsys):
    assert main(["bound", "--json", "--set", "anchors.*.power_w=0.3", "--dimension", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    units = {u["id"]: u for u in report["units"]}
    np.testing.assert_allclose([units["V1"]["crlb_noncoop_m"], units["V1"]["crlb_m"]], [1.466, 1.036], atol=5e-4)
    np.testing.assert_allclose([units["V2"]["crlb_noncoop_m"], units["V2"]["crlb_m"]], [0.837, 0.702], atol=5e-4)
    improvement_cm = [100 * (u["crlb_noncoop_m"] - u["crlb_m"]) for u in report["units"]]
    np.testing.assert_allclose(improvement_cm, [43.0, 13.5], atol=0.1)  # thesis: "about 43 and 14 cm"


def test_bound_table_lists_every_unit(capsys):
    assert main(["bound"]) == 0
    out = capsys.readouterr().out
    assert "V1" in out and "V2" in out and "improvement" in out


def test_run_default_writes_the_contract_files(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "CSGP" in out and "RMSE" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["complete"] is True and summary["engine"] == "local" and summary["trials"] == 1
    for unit in summary["units"]:
        assert {"id", "true", "estimate", "error_m", "crlb_m", "rmse_m"} <= unit.keys()
        np.testing.assert_allclose(np.linalg.norm(np.subtract(unit["estimate"], unit["true"])), unit["error_m"], rtol=1e-9)
    assert len(summary["residuals"]) == summary["iterations"]

    rows = list(csv.DictReader((tmp_path / "trace.csv").open()))
    assert list(rows[0]) == ["iteration", "unit", "x_m", "y_m", "z_m", "error_m", "residual"]
    n_frames = summary["iterations"] + 1
    assert len(rows) == 2 * n_frames
    last = {r["unit"]: r for r in rows if int(r["iteration"]) == summary["iterations"]}
    for unit in summary["units"]:
        np.testing.assert_allclose([float(last[unit["id"]][c]) for c in ("x_m", "y_m", "z_m")], unit["estimate"], atol=1e-8)

    rec = read_recording_summary(tmp_path / "run.rrd")
    assert rec["iterations"] == n_frames
    for path in ("world/anchors", "world/truth", "world/estimates/V1", "world/estimates/V2",
                 "metrics/error/V1", "metrics/residual"):
        assert path in rec["entity_paths"]


@pytest.mark.parametrize("algorithm", ["csgp", "ccgp", "mle"])
def test_run_monte_carlo_reports_statistics_next_to_the_crlb(tmp_path, algorithm, capsys):
    args = ["run", "--algorithm", algorithm, "--trials", "4", "--out", str(tmp_path), "--quiet", "--seed", "7"]
    if algorithm == "mle":
        args += ["--set", "algorithm.mle_starts=5"]
    assert main(args) == 0
    assert capsys.readouterr().out == ""  # --quiet
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["trials"] == 4 and s["seed"] == 7 and s["algorithm"] == algorithm
    assert s["mean_m"] <= s["rmse_m"] and 0 < s["median_m"] <= s["p90_m"]
    unit_rmse = np.array([u["rmse_m"] for u in s["units"]])
    np.testing.assert_allclose(np.sqrt(np.mean(unit_rmse**2)), s["rmse_m"], rtol=1e-12)


def test_run_without_cooperation_uses_the_noncooperative_bound(tmp_path):
    assert main(["run", "--no-coop", "--out", str(tmp_path), "--quiet"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["cooperative"] is False
    assert all(u["crlb_m"] == u["crlb_noncoop_m"] for u in s["units"])


@pytest.mark.parametrize("args, needle", [
    (["run", "nonexistent.toml"], "nonexistent.toml"),
    (["run", "--set", "anchors.*.powr_w=1"], "anchors.*.powr_w"),
    (["run", "--set", "noise.sigma_w=-1"], "noise.sigma_w"),
    (["run", "--set", "novalue"], "KEY=VALUE"),
    (["run", "--trials", "0"], "--trials"),
    (["bound", "--set", "units.V9.position=[1,1,1]"], "units.V9.position"),
])
def test_bad_input_exits_2_with_one_line_naming_the_problem(args, needle, capsys, tmp_path):
    assert main([*args, "--out", str(tmp_path)] if args[0] == "run" else args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_bad_scenario_file_names_file_and_field(tmp_path, capsys):
    src = (SCENARIOS_DIR / "keskin2018.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("power_w = 1.0", "power_w = nan", 1))
    assert main(["bound", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "power_w" in err


def _wait_until_iterating(proc: subprocess.Popen, cpu_s: float = 6.0, timeout_s: float = 300.0) -> None:
    """Wait until the run has spent ``cpu_s`` of CPU (imports take ~2 s), however loaded the machine."""
    import psutil

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        times = psutil.Process(proc.pid).cpu_times()
        if times.user + times.system >= cpu_s:
            return
        time.sleep(0.2)
    raise AssertionError("the run did not start iterating in time")


def test_sigint_leaves_valid_partial_output(tmp_path):
    """Ctrl-C during a long run: exit 130, summary marked incomplete, trace and recording readable."""
    cmd = [sys.executable, "-m", "coordinator.cli.main", "run", "--trials", "40", "--algorithm", "ccgp",
           "--set", "algorithm.max_iterations=100000", "--set", "algorithm.delta=0.0", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "COLUMNS": "120"})
    try:
        _wait_until_iterating(proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False
    assert 0 < summary["iterations"] < 100000
    rows = list(csv.DictReader((tmp_path / "trace.csv").open()))
    assert len(rows) == 2 * (summary["iterations"] + 1)
    assert read_recording_summary(tmp_path / "run.rrd")["iterations"] == summary["iterations"] + 1
