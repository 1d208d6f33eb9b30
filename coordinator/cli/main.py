"""The ``vlpnet`` command line (README.md: the commands, their outputs and exit codes).

Each command lives in ``coordinator/cli/commands/<name>.py`` and registers its own sub-parser.
Exit codes: 0 success, 2 bad input (one line naming the file, the field and the problem),
1 other failure, 130 interrupted (partial output written and marked incomplete).
"""

from __future__ import annotations

import argparse
import sys

from rich.console import Console
from rich.text import Text

from coordinator.errors import BadInput
from coordinator.run.interrupts import terminate_as_interrupt
from coordinator.cli.commands import bench, bound, converge, generate, locate, node, play, reproduce, run, sweep
from coordinator.scenario.errors import ScenarioError

__all__ = ["main", "build_parser"]

COMMANDS = (run, bound, sweep, converge, reproduce, play, locate, bench, generate, node)
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vlpnet", description=(
        "Cooperative visible-light positioning: CCGP/CSGP over an emulated optical channel."))
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    console, err = Console(), Console(stderr=True)
    try:
        with terminate_as_interrupt():  # kill (SIGTERM) ends a command like Ctrl-C, output written
            return args.handler(args, console)
    except (ScenarioError, BadInput) as exc:
        err.print(Text.assemble(("error: ", "bold red"), str(exc)), highlight=False, soft_wrap=True)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        err.print("interrupted")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
