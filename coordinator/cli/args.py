"""Arguments that several ``vlpnet`` commands share: the scenario, --set overrides, progress."""

from __future__ import annotations

import argparse
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from coordinator.errors import BadInput
from coordinator.scenario.model import Scenario, load_scenario
from coordinator.scenario.overrides import parse_overrides
from coordinator.scenario.shipped import DEFAULT_SCENARIO

__all__ = ["add_scenario_args", "scenario_from_args", "options_named", "progress_bar", "fmt"]


@contextmanager
def options_named(options: dict[str, str]) -> Iterator[None]:
    """Within the block, a library ``BadInput`` about argument A is re-raised with the prefix
    ``options[A]`` naming the option that supplied it, e.g. ``{"axes": "--set "}`` (library
    messages do not know the command line's flags)."""
    try:
        yield
    except BadInput as exc:
        if exc.argument not in options:
            raise
        raise BadInput(options[exc.argument] + str(exc)) from None


def add_scenario_args(p: argparse.ArgumentParser, *, optional: bool = True) -> None:
    """SCENARIO (optional: the thesis network), --set KEY=VALUE, --dimension."""
    if optional:
        p.add_argument("scenario", nargs="?", help=f"scenario TOML file (default: scenarios/{DEFAULT_SCENARIO.name})")
    else:
        p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                   help="override a scenario key, e.g. --set anchors.*.power_w=0.3 (repeatable)")
    p.add_argument("--dimension", type=int, choices=(2, 3), help="override scenario.dimension")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Load the scenario named on the command line and apply --set and --dimension."""
    scenario = load_scenario(args.scenario or DEFAULT_SCENARIO)
    with options_named({"overrides": "--set "}):
        overrides = parse_overrides(getattr(args, "set", None) or [])
    if getattr(args, "dimension", None):
        overrides["scenario.dimension"] = args.dimension
    return scenario.with_overrides(overrides) if overrides else scenario


@contextmanager
def progress_bar(console: Console, enabled: bool, label: str) -> Iterator[Callable[[int, int], None] | None]:
    """A transient progress bar with time left; yields callback(done, total), or None if disabled."""
    if not enabled:
        yield None
        return
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(label, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


def fmt(v: float | None, digits: int = 4) -> str:
    """A number for a table: 4 significant digits, None (an infinite bound) as 'inf'."""
    return "inf" if v is None else f"{v:.{digits}g}"
