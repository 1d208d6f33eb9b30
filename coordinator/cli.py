"""The ``vlpnet`` command line (DESIGN.md: the CLI contract).

Exit codes: 0 success, 2 bad input (one line naming the file, the field and the problem),
1 other failure, 130 interrupted (partial output written and marked incomplete).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from coordinator.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["main", "DEFAULT_SCENARIO"]

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "keskin2018.toml"

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class BadInput(Exception):
    """A command-line value that is not usable; reported in one line with exit code 2."""


# --- shared argument handling ----------------------------------------------------------------
def _parse_value(text: str) -> Any:
    """A TOML literal (number, bool, array, quoted string), or the bare text as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _overrides(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise BadInput(f"--set {pair!r}: expected KEY=VALUE, e.g. anchors.*.power_w=0.3")
        out[key.strip()] = _parse_value(value.strip())
    return out


def _scenario(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario or DEFAULT_SCENARIO)
    overrides = _overrides(getattr(args, "set", None) or [])
    if getattr(args, "dimension", None):
        overrides["scenario.dimension"] = args.dimension
    return scenario.with_overrides(overrides) if overrides else scenario


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help=f"scenario TOML file (default: {DEFAULT_SCENARIO.name})")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override a scenario key, e.g. --set anchors.*.power_w=0.3 (repeatable)")
    p.add_argument("--dimension", type=int, choices=(2, 3), help="override scenario.dimension")


@contextmanager
def _progress(console: Console, enabled: bool, label: str) -> Iterator[Any]:
    """A transient progress bar; yields a callback(done, total), or None when disabled."""
    if not enabled:
        yield None
        return
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(label, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


# --- vlpnet run --------------------------------------------------------------------------------
def _cmd_run(args: argparse.Namespace, console: Console) -> int:
    from coordinator.outputs import trial_history, write_summary, write_trace
    from coordinator.recording import write_run_recording
    from coordinator.runner import RunSpec, run_local

    scenario = _scenario(args)
    if args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = RunSpec(algorithm=args.algorithm, cooperative=False if args.no_coop else None,
                   trials=args.trials, seed=args.seed)
    label = f"{spec.algorithm or scenario.algorithm.name} x {args.trials} trial(s)"
    show = not args.quiet and console.is_terminal
    with _progress(console, show, label) as tick:
        outcome = run_local(scenario, spec, progress=tick)
    summary = write_summary(outcome, out / "summary.json")
    write_trace(outcome, out / "trace.csv")
    write_run_recording(out / "run.rrd", network=scenario.network(), truth=scenario.truth,
                        history=trial_history(outcome), residuals=outcome.result.residuals
                        if outcome.result.residuals is not None else np.zeros(0),
                        room=scenario.room, title=f"{scenario.name}: {outcome.algorithm}")
    if not args.quiet:
        console.print(_run_table(summary))
        console.print(f"wrote {out / 'summary.json'}, {out / 'trace.csv'}, {out / 'run.rrd'}")
    if outcome.interrupted:
        console.print("[yellow]interrupted: partial results written, summary marked incomplete[/]")
        return EXIT_INTERRUPTED
    return 0


def _fmt(v: float | None, digits: int = 4) -> str:
    return "inf" if v is None else f"{v:.{digits}g}"


def _run_table(s: dict[str, Any]) -> Table:
    coop = "cooperative" if s["cooperative"] else "non-cooperative"
    t = Table(title=f"{s['scenario']}: {s['algorithm'].upper()} ({coop}, {s['dimension']}-D, {s['trials']} trial(s), seed {s['seed']})")
    for col in ("unit", "true (m)", "estimate, trial 0 (m)", "error (m)", "RMSE (m)", "CRLB (m)"):
        t.add_column(col, justify="right")
    for u in s["units"]:
        t.add_row(u["id"], _vec(u["true"]), _vec(u["estimate"]), _fmt(u["error_m"]), _fmt(u["rmse_m"]), _fmt(u["crlb_m"]))
    t.add_section()
    t.add_row("all", "", f"mean {_fmt(s['mean_m'])}, median {_fmt(s['median_m'])}, p90 {_fmt(s['p90_m'])}",
              "", _fmt(s["rmse_m"]), _fmt(s["crlb_rmse_m"]))
    t.caption = (f"iterations {s['iterations_mean']:.0f} (mean), converged {100 * s['converged_fraction']:.0f}%, "
                 f"wall {s['wall_s']:.2f} s")
    return t


def _vec(v: list[float]) -> str:
    return "(" + ", ".join(f"{c:.3f}" for c in v) + ")"


# --- vlpnet bound ------------------------------------------------------------------------------
def _cmd_bound(args: argparse.Namespace, console: Console) -> int:
    from coordinator.runner import bounds

    scenario = _scenario(args)
    coop, noncoop = bounds(scenario)

    def num(v: float) -> float | None:
        return float(v) if np.isfinite(v) else None

    report = {
        "scenario": scenario.name,
        "dimension": scenario.dimension,
        "units": [{"id": u, "crlb_m": num(c), "crlb_noncoop_m": num(n)}
                  for u, c, n in zip(scenario.unit_ids, coop, noncoop)],
        "crlb_rmse_m": num(np.sqrt(np.mean(coop**2))),
        "crlb_noncoop_rmse_m": num(np.sqrt(np.mean(noncoop**2))),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    t = Table(title=f"{scenario.name}: CRLB per unit ({scenario.dimension}-D, sqrt tr of the unit's block of J^-1)")
    for col in ("unit", "non-cooperative (m)", "cooperative (m)", "improvement (cm)"):
        t.add_column(col, justify="right")
    for u in report["units"]:
        gain = None if u["crlb_m"] is None or u["crlb_noncoop_m"] is None else 100 * (u["crlb_noncoop_m"] - u["crlb_m"])
        t.add_row(u["id"], _fmt(u["crlb_noncoop_m"]), _fmt(u["crlb_m"]), _fmt(gain, 3))
    t.add_section()
    t.add_row("RMS", _fmt(report["crlb_noncoop_rmse_m"]), _fmt(report["crlb_rmse_m"]), "")
    console.print(t)
    return 0


# --- entry point ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vlpnet", description=(
        "Cooperative visible-light positioning: CCGP/CSGP over an emulated optical channel."))
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="localise the units of a scenario (default: thesis Fig. 5.2)",
                         description="Run CSGP, CCGP or the multistart MLE on a scenario; writes "
                                     "summary.json, trace.csv and run.rrd to --out.")
    _add_scenario_args(run)
    run.add_argument("--algorithm", choices=("csgp", "ccgp", "mle"), help="default: the scenario's")
    run.add_argument("--no-coop", action="store_true", help="use the ceiling links only")
    run.add_argument("--engine", choices=("local",), default="local", help="execution engine")
    run.add_argument("--trials", type=int, default=1, help="Monte Carlo trials (default 1)")
    run.add_argument("--seed", type=int, help="measurement seed (default: the scenario's)")
    run.add_argument("--out", default="out", help="output directory (default: ./out)")
    run.add_argument("--quiet", action="store_true", help="print nothing but errors")
    run.set_defaults(handler=_cmd_run)

    bound = sub.add_parser("bound", help="per-unit CRLBs, cooperative and not",
                           description="Cramér-Rao lower bounds of every unit (thesis eqs. 5.11-5.12).")
    _add_scenario_args(bound)
    bound.add_argument("--json", action="store_true", help="print JSON instead of a table")
    bound.set_defaults(handler=_cmd_bound)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    console = Console(stderr=False)
    err = Console(stderr=True)
    try:
        return args.handler(args, console)
    except (ScenarioError, BadInput) as exc:
        err.print(Text.assemble(("error: ", "bold red"), str(exc)), highlight=False)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        err.print("interrupted")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
