"""``ScenarioError`` and the mapping of pydantic and TOML errors onto it, so every bad file fails with one line.

The line is "<file>: <field>: <problem>". Fields are dotted paths with 0-based indices into the
arrays of tables, as the file is read top to bottom: ``units[1].pds[0].normal``,
``anchors[2].power_w``, ``noise.sigma_w``. A TOML syntax error names its place as
``line 3, column 7``; a problem with the file as a whole names ``<file>``.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from coordinator.scenario.schema import Section, schema_sections

__all__ = ["ScenarioError", "describe_value", "validation_error", "toml_error"]


class ScenarioError(ValueError):
    """A scenario that cannot be used; ``str()`` is one line "<source>: <field>: <problem>".

    The CLI turns it into exit code 2.
    """

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        super().__init__(f"{source}: {field}: {problem}")


def describe_value(value: Any) -> str:
    """The TOML name of a value's type, for "expected X, got Y"."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


_EXPECTED = {
    "float_type": "a number",
    "int_type": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "list_type": "a list",
    "model_type": "a table",
    "model_attributes_type": "a table",
    "dict_type": "a table",
}

_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def _names(loc: tuple[str | int, ...]) -> tuple[str, ...]:
    return tuple(p for p in loc if isinstance(p, str))


def _field_path(loc: tuple[str | int, ...], sections: Mapping[tuple[str, ...], Section]) -> str:
    """("units", 1, "pds", 0, "normal") -> "units[1].pds[0].normal"; union tags are dropped."""
    out, names = "", ()
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        names += (part,)
        section = sections.get(names)
        if section is None or not section.tagged:
            out += f".{part}" if out else part
    return out or "<file>"


def _problem(err: Mapping[str, Any], sections: Mapping[tuple[str, ...], Section]) -> str:
    """A short plain-English problem for one pydantic error."""
    kind, loc, value, ctx = err["type"], err["loc"], err.get("input"), err.get("ctx") or {}
    if kind == "missing":
        section = sections.get(_names(loc))
        if section is not None:
            brackets = "[[{}]]" if section.array else "[{}]"
            return "missing required section " + brackets.format(".".join(_names(loc)))
        return "missing required key"
    if kind == "extra_forbidden":
        parent = sections.get(_names(loc)[:-1])
        hint = difflib.get_close_matches(str(loc[-1]), list(parent.model.model_fields), n=1) if parent else []
        return "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "")
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {describe_value(value)}"
    if kind == "finite_number":
        return f"must be a finite number, got {value}"
    if kind in _BOUNDS:
        return f"must be {_BOUNDS[kind]} {next(iter(ctx.values())):g}, got {value}"
    if kind in ("too_short", "too_long"):
        if kind == "too_short" and ctx["min_length"] == 1:
            return "must not be empty"
        return f"must be a list of 3 numbers, got {ctx['actual_length']}"
    if kind == "literal_error":
        return f"must be {ctx['expected']}, got {value!r}"
    if kind == "union_tag_invalid":
        return f"unknown noise model {ctx['tag']!r} (known: {ctx['expected_tags']})"
    if kind == "string_pattern_mismatch":
        return f"ids may only use letters, digits, '_' and '-', got {value!r}"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"][0].lower() + err["msg"][1:]


def validation_error(exc: ValidationError, source: str, schema: type[BaseModel]) -> ScenarioError:
    """The first error of validating a file against ``schema``, unknown keys first: a misspelt
    key also shows up as a missing one."""
    sections = schema_sections(schema)
    errors = exc.errors()
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    return ScenarioError(source, _field_path(err["loc"], sections), _problem(err, sections))


_TOML_PLACE = re.compile(r"^(?P<msg>.*?)\s*\(at (?P<place>line \d+, column \d+|end of document)\)$")


def toml_error(exc: tomllib.TOMLDecodeError, source: str) -> ScenarioError:
    """A TOML syntax error, placed at its "line L, column C" when the parser names it."""
    m = _TOML_PLACE.match(str(exc))
    place, msg = (m["place"], m["msg"]) if m else ("<file>", str(exc))
    return ScenarioError(source, place, f"TOML syntax error: {msg[0].lower() + msg[1:]}")
