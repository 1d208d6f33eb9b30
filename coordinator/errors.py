"""The typed errors of the library that the command line turns into one line and exit code 2."""

from __future__ import annotations

__all__ = ["BadInput"]


class BadInput(ValueError):
    """A user-supplied value that is not usable: reported in one line, exit code 2.

    ``argument`` names the library parameter the value came in by (``"axes"``, ``"workers"``), so
    that the command line can say which of its options it was: library messages never name flags.
    """

    def __init__(self, message: str, *, argument: str | None = None) -> None:
        super().__init__(message)
        self.argument = argument
