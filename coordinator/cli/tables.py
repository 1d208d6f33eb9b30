"""Tables that several ``vlpnet`` commands print."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from coordinator.cli.args import fmt

__all__ = ["run_table", "health_warning"]

_LISTED = 12  # unit ids named in a warning before "+N more"


def run_table(s: dict[str, Any]) -> Table:
    """Per-unit truth, estimate, error, RMSE and CRLB of a run's summary.json, with the totals.

    A distributed run's summary (it has ``health``) adds a health column per unit (losses,
    rejoins, downtime, a missing final report) and its caption counts convergence only over the
    units that stayed up.
    """
    coop = "cooperative" if s["cooperative"] else "non-cooperative"
    health = s.get("health")
    t = Table(title=f"{s['scenario']}: {s['algorithm'].upper()}, {coop}, {s['dimension']}-D, "
                    f"{s['trials']} trial(s), seed {s['seed']}")
    t.add_column("unit")
    for col in ("true (m)", "estimate (m)", "error (m)", "RMSE (m)", "CRLB (m)"):
        t.add_column(col, justify="right")
    if health is not None:
        t.add_column("health")
    for u in s["units"]:
        row = [u["id"], _vec(u["true"]), _vec(u["estimate"]), fmt(u["error_m"]), fmt(u["rmse_m"]), fmt(u["crlb_m"])]
        t.add_row(*row, *([] if health is None else [_unit_health(u.get("comms"))]))
    t.add_section()
    t.add_row("all", "", "", "", fmt(s["rmse_m"]), fmt(s["crlb_rmse_m"]), *([] if health is None else [""]))
    t.caption = (f"error over {s['trials']} trial(s) x units: mean {fmt(s['mean_m'])} m, median {fmt(s['median_m'])} m, "
                 f"p90 {fmt(s['p90_m'])} m\niterations {s['iterations_mean']:.0f} (mean), "
                 f"{_convergence(s)}, wall {s['wall_s']:.2f} s; estimate of trial 0")
    return t


def _convergence(s: dict[str, Any]) -> str:
    h = s.get("health")
    if h is None or (not h["lost"] and not h["never_reported"]):
        return f"converged {100 * s['converged_fraction']:.0f}%"
    n = h["units"]
    issues = [f"{len(h['lost'])} of {n} units lost ({len(h['rejoined'])} rejoined)"] if h["lost"] else []
    if h["never_reported"]:
        issues.append(f"{len(h['never_reported'])} of {n} never reported")
    verdict = (f"converged on the {h['converged_units']} of {n} units that stayed up" if s["converged"]
               else "not converged")
    return f"{verdict}; {', '.join(issues)}, downtime {h['downtime_s']:.2f} s"


def _unit_health(c: dict[str, Any] | None) -> str:
    """One unit's record in a few words: "ok", or its losses, rejoins, downtime and missing report."""
    if c is None:
        return ""
    words = []
    if c["lost"]:
        words += [f"lost {len(c['lost'])}", f"rejoined {len(c['rejoined'])}", f"down {c['downtime_s']:.2f} s"]
    if not c["reported"]:
        words.append("not reported")
    return ", ".join(words) or "ok"


def health_warning(s: dict[str, Any]) -> str | None:
    """One line on a distributed run's lost, rejoined and unreported units; None for a healthy run
    (or a summary without ``health``), e.g. "warning: 3 units lost (V7, V12, V40), 2 rejoined,
    1 never reported (V40)"."""
    h = s.get("health")
    if h is None or (not h["lost"] and not h["never_reported"]):
        return None
    parts = []
    if h["lost"]:
        n = len(h["lost"])
        parts += [f"{n} unit{'s' if n != 1 else ''} lost ({_ids(h['lost'])})", f"{len(h['rejoined'])} rejoined"]
    if h["never_reported"]:
        n = len(h["never_reported"])
        parts.append(f"{n}{' unit' + ('s' if n != 1 else '') if not h['lost'] else ''} never reported "
                     f"({_ids(h['never_reported'])})")
    return "warning: " + ", ".join(parts)


def _ids(ids: list[str]) -> str:
    more = len(ids) - _LISTED
    return ", ".join(ids[:_LISTED]) + (f", +{more} more" if more > 0 else "")


def _vec(v: list[float]) -> str:
    return " ".join(f"{c:.2f}" for c in v)
