"""The run table and the health warning of a distributed run's summary."""

import io

from rich.console import Console

from coordinator.cli.tables import health_warning, run_table
from coordinator.distributed.outputs import health_record


def _comms(lost=0, rejoined=0, downtime_s=0.0, reported=True):
    return {"lost": [{"t_s": 1.0, "iteration": 3}] * lost, "rejoined": [{"t_s": 2.0, "iteration": 5}] * rejoined,
            "downtime_s": downtime_s, "reported": reported}


def _summary(comms, converged=True):
    units = [{"id": u, "true": [0.0, 0.0, 1.0], "estimate": [0.0, 0.0, 1.0], "error_m": 0.0, "rmse_m": 0.0,
              "crlb_m": 0.1, "comms": c} for u, c in comms.items()]
    s = {"scenario": "s", "algorithm": "csgp", "cooperative": True, "dimension": 2, "trials": 1, "seed": 1,
         "units": units, "rmse_m": 0.0, "crlb_rmse_m": 0.1, "mean_m": 0.0, "median_m": 0.0, "p90_m": 0.0,
         "iterations_mean": 40.0, "converged": converged, "converged_fraction": float(converged), "wall_s": 1.0}
    s["health"] = health_record(comms, converged=converged)
    return s


def _text(table) -> str:
    """The printed table; a caption wraps at the table's width, so runs of spaces count as one."""
    c = Console(file=io.StringIO(), width=250)
    c.print(table)
    return c.file.getvalue()


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_health_record_counts_convergence_over_the_units_that_stayed_up():
    h = health_record({"V1": _comms(), "V2": _comms(lost=2, rejoined=1, downtime_s=3.0, reported=False),
                       "V3": _comms(lost=1, rejoined=1, downtime_s=1.5), "V4": _comms(reported=False)}, converged=True)
    assert h["lost"] == ["V2", "V3"] and h["rejoined"] == ["V2", "V3"] and h["down_at_end"] == ["V2"]
    assert h["never_reported"] == ["V2", "V4"] and h["stayed_up"] == 1 and h["losses"] == 3
    assert h["downtime_s"] == 4.5 and not h["converged"]
    assert h["converged_units"] == 1 and h["converged_fraction"] == 0.25
    assert health_record({"V1": _comms()}, converged=False)["converged_fraction"] == 0.0


def test_a_run_with_lost_units_warns_and_never_reads_converged_100():
    comms = {f"V{j}": _comms() for j in range(1, 41)}
    comms["V7"] = _comms(lost=1, rejoined=1, downtime_s=2.0)
    comms["V12"] = _comms(lost=1, rejoined=1, downtime_s=1.0)
    comms["V40"] = _comms(lost=1, downtime_s=5.0, reported=False)
    s = _summary(comms)
    assert health_warning(s) == "warning: 3 units lost (V7, V12, V40), 2 rejoined, 1 never reported (V40)"
    text = _text(run_table(s))
    assert "converged 100%" not in text
    assert "converged on the 37 of 40 units that stayed up; 3 of 40 units lost (2 rejoined), 1 of 40 never reported" in _flat(text)
    v40 = next(line for line in text.splitlines() if "V40" in line)
    assert "lost 1, rejoined 0, down 5.00 s, not reported" in v40
    assert "ok" in next(line for line in text.splitlines() if "V1 " in line)


def test_a_healthy_run_has_no_warning_and_a_long_list_of_ids_is_cut():
    healthy = _summary({"V1": _comms(), "V2": _comms()})
    assert health_warning(healthy) is None and "converged 100%" in _text(run_table(healthy))
    unreported = _summary({"V1": _comms(), "V2": _comms(reported=False)}, converged=False)
    assert health_warning(unreported) == "warning: 1 unit never reported (V2)"
    assert "not converged; 1 of 2 never reported" in _flat(_text(run_table(unreported)))
    many = _summary({f"V{j}": _comms(lost=1) for j in range(1, 21)}, converged=False)
    assert health_warning(many).startswith("warning: 20 units lost (V1, V2, ") and ", +8 more), 0 rejoined" in health_warning(many)
