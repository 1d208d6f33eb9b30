"""``KEY=VALUE`` overrides of scenario keys, as typed on a command line or in a sweep's axes."""

from __future__ import annotations

import tomllib
from typing import Any

from coordinator.errors import BadInput

__all__ = ["parse_value", "parse_overrides"]


def parse_value(text: str) -> Any:
    """A TOML literal (number, bool, array, quoted string), or the bare text as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """KEY=VALUE pairs as a mapping of dotted scenario keys to values (BadInput, argument "overrides")."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise BadInput(f"{pair!r}: expected KEY=VALUE, e.g. anchors.*.power_w=0.3", argument="overrides")
        out[key.strip()] = parse_value(value.strip())
    return out
