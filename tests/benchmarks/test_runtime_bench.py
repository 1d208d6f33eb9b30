"""The runtime benchmark runs and reports every figure (values are printed, never asserted)."""

import math

from benchmarks.runtime_bench import measure_one


def test_runtime_bench_reports_every_figure_for_both_engines():
    local = measure_one("local", 2, 5)
    tasks = measure_one("tasks", 2, 5)
    floor = measure_one("floor", 2, 5)
    assert math.isfinite(floor["round_median_ms"]) and floor["put_us"] > 0 and floor["deliveries_per_round"] >= 2
    for row in (local, tasks):
        assert {"rounds_per_s", "round_median_ms", "round_p99_ms", "peak_rss_mb", "wall_s"} <= set(row)
        assert math.isfinite(row["round_median_ms"]) and row["peak_rss_mb"] > 0
    assert tasks["stop_reason"] == "max_iterations"
    assert tasks["messages_per_agent_round"] >= 1.0 and tasks["bytes_per_agent_round"] >= tasks["est_payload_bytes"]


def test_runtime_bench_run_returns_flat_prefixed_keys(monkeypatch):
    import benchmarks.runtime_bench as rb

    monkeypatch.setattr(rb, "_isolated", lambda engine, n, rounds: rb.measure_one(engine, n, rounds))
    monkeypatch.setattr(rb, "QUICK", {"tasks": (2,), "workers": (), "processes": (), "rounds": 3})
    out = rb.run(quick=True)
    assert out["runtime_rounds"] == 3 and "runtime_tasks_n2_round_median_ms" in out
    assert "runtime_ratio_tasks_local_n2" in out and all(k.startswith("runtime_") for k in out)
    assert {"runtime_ratio_tasks_local_steps_n2", "runtime_ratio_tasks_floor_n2", "runtime_floor_n2_put_us"} <= set(out)
