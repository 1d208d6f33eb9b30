"""`vlpnet play`: the files it writes, bad input (exit 2, one line), interrupted playbacks."""

import csv
import json
import os
import signal

import pytest

from coordinator.cli.main import main
from coordinator.playback.loop import Playback
from rerun.chunk import RrdReader

SMALL = """
[scenario]
name = "small"
seed = 3
[[vehicle_types]]
id = "car"
[[vehicle_types]]
id = "truck"
length_m = 12.0
height_m = 3.8
[street_lights]
length_m = 400.0
[trajectories]
generator = "highway"
duration_s = 1.5
[trajectories.highway]
vehicles = 8
length_m = 400.0
spread_m = 120.0
"""


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _rows(path):
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_play_writes_trace_summary_figures_and_recording(small, tmp_path):
    out = tmp_path / "o"
    assert main(["play", str(small), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] and s["epochs"] == 16 and s["vehicles"] == 8 and s["engine"] == "local"
    assert set(s["modes"]) == {"cooperative", "non_cooperative"}
    for m in s["modes"].values():
        assert len(m["vehicles"]) == 8 and 0 < m["availability"] <= 1 and m["median_m"] < 1.0
    rows = _rows(out / "trace.csv")
    assert len(rows) == 2 * 8 * 16
    assert {"epoch", "time_s", "vehicle", "true_x_m", "est_x_m", "error_m", "crlb_m", "links"} <= set(rows[0])
    for name in ("errors.png", "cdf.png", "play.rrd"):
        assert (out / name).stat().st_size > 1000
    reader = RrdReader(out / "play.rrd")
    entities = {c.entity_path.lstrip("/") for c in reader.store(store=reader.recordings()[0]).stream().to_chunks()}
    assert {"world/vehicles", "world/links", "world/leds", "world/anchors", "world/trails/true",
            "world/trails/coop", "world/estimates/noncoop", "metrics/median/coop"} <= entities
    assert any(e.startswith("metrics/error/coop/veh") for e in entities)


def test_play_no_coop_plays_one_mode(small, tmp_path):
    out = tmp_path / "o"
    assert main(["play", str(small), "--out", str(out), "--quiet", "--no-coop", "--no-recording", "--epochs", "3"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert list(s["modes"]) == ["non_cooperative"] and s["epochs"] == 3 and not (out / "play.rrd").exists()


def test_play_algorithm_option_overrides_the_scenario(small, tmp_path):
    traces = {}
    for algorithm in (None, "csgp"):
        out = tmp_path / str(algorithm)
        extra = [] if algorithm is None else ["--algorithm", algorithm]
        assert main(["play", str(small), "--out", str(out), "--quiet", "--no-recording", "--epochs", "6", *extra]) == 0
        s = json.loads((out / "summary.json").read_text())
        assert s["algorithm"] == (algorithm or "csgp-ml")
        traces[algorithm] = (out / "trace.csv").read_text()
    assert traces[None] != traces["csgp"]


def test_play_same_seed_same_trace(small, tmp_path):
    for d in ("a", "b"):
        assert main(["play", str(small), "--out", str(tmp_path / d), "--quiet", "--no-recording", "--epochs", "4",
                     "--seed", "7"]) == 0
    assert (tmp_path / "a" / "trace.csv").read_text() == (tmp_path / "b" / "trace.csv").read_text()


def test_play_fcd_replaces_trajectories(small, tmp_path, repo_root):
    out = tmp_path / "o"
    fcd = repo_root / "tests" / "coordinator" / "fixtures" / "fcd_small.xml"
    assert main(["play", str(small), "--fcd", str(fcd), "--out", str(out), "--quiet", "--no-recording"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert [v["id"] for v in s["modes"]["cooperative"]["vehicles"]] == ["east", "north", "sw"]
    assert s["conditions"]["vehicles_started"] == 3 and s["conditions"]["vehicles_stopped"] == 1


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--epochs", "0"], "--epochs must be >= 1"),
        (["--fcd", "missing.xml"], "missing.xml: line 0: no such file"),
    ],
)
def test_play_bad_input_exits_2_with_one_line(small, tmp_path, capsys, extra, message):
    assert main(["play", str(small), "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_play_bad_scenario_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nname = "x"\n[[vehicle_types]]\nid = "car"\nlength_m = -4\n')
    assert main(["play", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "vehicle_types[0].length_m: must be > 0" in capsys.readouterr().err


def test_play_engine_failure_exits_1_with_one_line_and_keeps_the_epochs_played(small, tmp_path, monkeypatch, capsys):
    from agents.playback.engine import PlaybackError

    real_epoch = Playback._epoch

    def fail_at_four(self, k, *args):
        if k == 4:
            raise PlaybackError("epoch 4: no estimate from vehicles [2] within 120 s")
        return real_epoch(self, k, *args)

    monkeypatch.setattr(Playback, "_epoch", fail_at_four)
    out = tmp_path / "o"
    assert main(["play", str(small), "--out", str(out), "--quiet", "--no-recording"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: playback stopped after 4 epochs: epoch 4: no estimate") and "\n" not in err
    s = json.loads((out / "summary.json").read_text())
    assert not s["complete"] and s["epochs"] == 4 and "vehicles [2]" in s["error"]
    assert {int(r["epoch"]) for r in _rows(out / "trace.csv")} == set(range(4))


def _ctrl_c():
    raise KeyboardInterrupt


def _kill():
    os.kill(os.getpid(), signal.SIGTERM)


@pytest.mark.parametrize("stop", [_ctrl_c, _kill], ids=["ctrl-c", "sigterm"])
def test_play_interrupted_writes_partial_output(small, tmp_path, monkeypatch, stop):
    real_epoch = Playback._epoch

    def stop_at_five(self, k, *args):
        if k == 5:
            stop()
        return real_epoch(self, k, *args)

    monkeypatch.setattr(Playback, "_epoch", stop_at_five)
    out = tmp_path / "o"
    assert main(["play", str(small), "--out", str(out), "--quiet"]) == 130
    s = json.loads((out / "summary.json").read_text())
    assert not s["complete"] and s["epochs"] == 5
    assert {int(r["epoch"]) for r in _rows(out / "trace.csv")} == set(range(5))
    assert (out / "play.rrd").exists() and (out / "errors.png").exists()


def test_play_engine_zenoh_writes_the_local_engines_trace(small, tmp_path):
    for engine in ("local", "zenoh"):
        assert main(["play", str(small), "--engine", engine, "--epochs", "6", "--no-recording", "--quiet",
                     "--out", str(tmp_path / engine)]) == 0
    summary = json.loads((tmp_path / "zenoh" / "summary.json").read_text())
    assert summary["engine"] == "zenoh" and summary["complete"] and summary["error"] is None
    messages = summary["messages"]
    assert set(messages["by_mode"]) == {"cooperative", "non_cooperative"}
    for counters in messages["by_mode"].values():  # the engines' own counters, per mode
        assert counters["coordinator"]["published"] > 0 and counters["coordinator"]["invalid"] == 0
        assert counters["agents"]["sent"] > 0 and counters["agents"]["invalid"] == 0
        assert counters["membership"]["started"] > 0
    assert messages["sent"] == sum(c["coordinator"]["published"] + c["agents"]["sent"]
                                   for c in messages["by_mode"].values())
    assert messages["received"] > 0 and messages["dropped"] == 0
    local = json.loads((tmp_path / "local" / "summary.json").read_text())["messages"]
    assert local == {"sent": 0, "received": 0, "dropped": 0}  # in-process: no messages
    rows = {e: list(csv.DictReader(open(tmp_path / e / "trace.csv"))) for e in ("local", "zenoh")}
    assert len(rows["zenoh"]) == len(rows["local"]) > 0
    for a, b in zip(rows["local"], rows["zenoh"]):
        assert (a["vehicle"], a["epoch"], a["fix"]) == (b["vehicle"], b["epoch"], b["fix"])
        for col in ("est_x_m", "est_y_m"):
            if a[col]:
                assert abs(float(a[col]) - float(b[col])) <= 2e-6  # the CSV prints 6 decimals


def test_play_the_shipped_sumo_trace(repo_root, tmp_path):
    """`vlpnet play scenarios/highway.toml --fcd scenarios/sumo/highway.fcd.xml` (a trace SUMO wrote)."""
    out = tmp_path / "sumo"
    assert main(["play", str(repo_root / "scenarios" / "highway.toml"), "--fcd",
                 str(repo_root / "scenarios" / "sumo" / "highway.fcd.xml"), "--epochs", "8", "--no-recording",
                 "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["vehicles"] == 40 and summary["epochs"] == 8 and summary["fcd"].endswith("highway.fcd.xml")
    rows = list(csv.DictReader(open(out / "trace.csv")))
    assert {r["vehicle"] for r in rows} <= {f"cars.{k}" for k in range(34)} | {f"trucks.{k}" for k in range(6)}
    assert any(r["fix"] == "1" for r in rows)


def test_play_zenoh_in_worker_processes_realtime_reports_late_epochs(small, tmp_path, capsys):
    out = tmp_path / "rt"
    assert main(["play", str(small), "--engine", "zenoh", "--processes", "2", "--realtime", "--no-coop",
                 "--epochs", "4", "--no-recording", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["realtime"]["paced"]
    late = summary["realtime"]["late_epochs"]
    assert 0 <= late <= 4 and summary["realtime"]["max_late_s"] >= 0
    printed = capsys.readouterr().out
    assert f"realtime: {late} of 4 epochs late" in printed and "/estimate/*" in printed
    local = tmp_path / "local"
    assert main(["play", str(small), "--no-coop", "--epochs", "4", "--no-recording", "--quiet", "--out", str(local)]) == 0
    rows = {d: _rows(d / "trace.csv") for d in (out, local)}
    assert [(r["vehicle"], r["est_x_m"], r["est_y_m"]) for r in rows[out]] == \
        [(r["vehicle"], r["est_x_m"], r["est_y_m"]) for r in rows[local]]


@pytest.mark.parametrize("extra, message", [
    (["--processes", "2"], "--processes and --listen apply to --engine zenoh"),
    (["--engine", "zenoh", "--processes", "-1"], "--processes must be >= 0"),
])
def test_play_bad_processes_exits_2(small, tmp_path, capsys, extra, message):
    assert main(["play", str(small), "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    assert message in capsys.readouterr().err
