"""Tables that several ``vlpnet`` commands print."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from coordinator.cli.args import fmt

__all__ = ["run_table"]


def run_table(s: dict[str, Any]) -> Table:
    """Per-unit truth, estimate, error, RMSE and CRLB of a run's summary.json, with the totals."""
    coop = "cooperative" if s["cooperative"] else "non-cooperative"
    t = Table(title=f"{s['scenario']}: {s['algorithm'].upper()}, {coop}, {s['dimension']}-D, "
                    f"{s['trials']} trial(s), seed {s['seed']}")
    t.add_column("unit")
    for col in ("true (m)", "estimate (m)", "error (m)", "RMSE (m)", "CRLB (m)"):
        t.add_column(col, justify="right")
    for u in s["units"]:
        t.add_row(u["id"], _vec(u["true"]), _vec(u["estimate"]), fmt(u["error_m"]), fmt(u["rmse_m"]), fmt(u["crlb_m"]))
    t.add_section()
    t.add_row("all", "", "", "", fmt(s["rmse_m"]), fmt(s["crlb_rmse_m"]))
    t.caption = (f"error over {s['trials']} trial(s) x units: mean {fmt(s['mean_m'])} m, median {fmt(s['median_m'])} m, "
                 f"p90 {fmt(s['p90_m'])} m\niterations {s['iterations_mean']:.0f} (mean), "
                 f"converged {100 * s['converged_fraction']:.0f}%, wall {s['wall_s']:.2f} s; estimate of trial 0")
    return t


def _vec(v: list[float]) -> str:
    return " ".join(f"{c:.2f}" for c in v)


