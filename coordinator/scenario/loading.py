"""The one TOML loader of scenario files (room and playback), so both fail on a bad file with the same one-line errors."""

from __future__ import annotations

import os
import tomllib
from collections.abc import Callable
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from coordinator.scenario.errors import ScenarioError, describe_value, toml_error, validation_error

__all__ = ["load_toml", "validated"]

T = TypeVar("T")
M = TypeVar("M", bound=BaseModel)


def load_toml(path: str | os.PathLike[str], build: Callable[[dict[str, Any], str], T]) -> T:
    """Read the TOML file at ``path`` and return ``build(data, source)``; every failure is a ``ScenarioError``."""
    source = os.fspath(path)
    try:
        with open(source, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(source, "<file>", "no such file") from None
    except IsADirectoryError:
        raise ScenarioError(source, "<file>", "is a directory, not a scenario file") from None
    except PermissionError:
        raise ScenarioError(source, "<file>", "permission denied") from None
    except UnicodeDecodeError:
        raise ScenarioError(source, "<file>", "not UTF-8 text") from None
    except OSError as exc:
        raise ScenarioError(source, "<file>", f"cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise toml_error(exc, source) from None
    return build(data, source)


def validated(schema: type[M], data: Any, source: str) -> M:
    """``data`` (parsed TOML) validated against ``schema``; the first problem is a ``ScenarioError``."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "<file>", f"expected a table, got {describe_value(data)}")
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, source, schema) from None
