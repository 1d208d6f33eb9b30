"""The files a distributed run leaves behind: the local run's summary.json, trace.csv and run.rrd,
with the runtime's own record (run id, endpoints, stop reason, faults, per-unit comms) added."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from coordinator.distributed.launch import DistributedOutcome
from coordinator.run.outputs import atomic_write_text, run_residuals, summary_dict, trial_history, write_trace
from coordinator.run.recording import write_run_recording

__all__ = ["write_distributed_outputs"]


def write_distributed_outputs(dist: DistributedOutcome, out: Path) -> dict[str, Any]:
    """summary.json, trace.csv and run.rrd of a distributed run (summary first: it is the record)."""
    o = dist.outcome
    summary = summary_dict(o, engine="zenoh", messages=dist.messages)
    summary["runtime"] = {
        "run_id": dist.run_id, "mode": dist.mode, "endpoints": list(dist.endpoints), "stop_reason": dist.stop_reason,
        "schedule": o.scenario.algorithm.schedule, "faults": dist.faults, "node_errors": dist.errors,
        "units": dist.units,
    }
    for u in summary["units"]:
        u["comms"] = dist.units[u["id"]]
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write_trace(o, out / "trace.csv")
    sc = o.scenario
    write_run_recording(out / "run.rrd", network=sc.network(), truth=sc.truth, history=trial_history(o),
                        residuals=run_residuals(o), room=sc.room, title=f"{sc.name}: {o.algorithm} (zenoh)")
    return summary
