"""`vlpnet bench`: the command runs its suites and writes their figures (never asserts timings)."""

from __future__ import annotations

import json
import math

import pytest

from coordinator.cli.main import main


def test_bench_quick_json_writes_the_engine_keys(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--suite", "engine", "--quick", "--trials", "20,40", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["suites"] == ["engine"]
    for key in ("csgp_trials_per_s", "csgp_speedup_vs_mle", "ccgp_trials_per_s", "ccgp_speedup_vs_mle",
                "mle_s_per_trial", "csgp_peak_mib_20", "csgp_peak_mib_40", "csgp_memory_growth",
                "csgp_fused_speedup_vs_steps", "csgp_steps_s_per_trial_one_at_a_time"):
        assert math.isfinite(figures[key]) and figures[key] > 0, key
    assert figures["csgp_trials_growth"] == 2.0


def test_bench_unknown_suite_exits_with_bad_input(capsys):
    assert main(["bench", "--suite", "nope"]) == 2
    assert "--suite 'nope'" in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["ten", "0,100", ""])
def test_bench_bad_trial_list_is_rejected(bad, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--trials", bad])
    assert exc.value.code == 2
    assert "--trials" in capsys.readouterr().err
