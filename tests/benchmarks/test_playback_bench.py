"""The playback bench reports its figures (measured, never asserted on)."""

import argparse

from benchmarks.playback_bench import run


def test_playback_bench_reports_rate_realtime_factor_and_memory():
    f = run(argparse.Namespace(epochs=3, engine="local"))
    assert f["epochs"] == 3 and f["vehicles"] == 50 and f["simulated_s"] > 0
    assert f["epochs_per_s"] > 0 and f["realtime_factor"] > 0 and f["peak_rss_mib"] > 0
