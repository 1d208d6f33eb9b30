"""Declared parameter constraints of the estimators (after scikit-learn's ``_parameter_constraints``
and ``sklearn.utils._param_validation``).

An estimator is a frozen keyword-only dataclass whose class declares, for every parameter, what
values it takes::

    PARAMETER_CONSTRAINTS = {"iterations": Interval(int, 1, None), "tol": Interval(float, 0, None)}

``Validated.__post_init__`` checks the values against the table merged along the class's bases,
so a bad parameter raises ValueError naming it when the estimator is built. Each constraint can
also give a value it rejects (``invalid``), which the contract tests feed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

__all__ = ["Constraint", "Interval", "Boolean", "OneOf", "TupleOf", "Optional", "Validated", "check_parameters"]


class Constraint(Protocol):
    def accepts(self, value: Any) -> bool: ...

    def describe(self) -> str: ...

    def invalid(self) -> Any: ...


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


@dataclass(frozen=True)
class Interval:
    """A finite int (``kind = int``) or real number (``kind = float``, ints accepted) in [low, high].

    low, high : bounds, None for unbounded; closed : which bounds belong to the interval.
    """

    kind: type
    low: float | None
    high: float | None
    closed: Literal["both", "left", "right", "neither"] = "both"

    def accepts(self, value: Any) -> bool:
        if _is_bool(value) or not isinstance(value, Integral if self.kind is int else Real):
            return False
        if not np.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (value == self.low and self.closed in ("right", "neither"))):
            return False
        return self.high is None or (value < self.high or (value == self.high and self.closed in ("left", "both")))

    def describe(self) -> str:
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        low = "-inf" if self.low is None else self.low
        high = "inf" if self.high is None else self.high
        return f"a finite {self.kind.__name__} in {left}{low}, {high}{right}"

    def invalid(self) -> Any:
        if self.low is not None:
            return self.kind(self.low - 1)
        return self.kind(self.high + 1) if self.high is not None else float("nan")


@dataclass(frozen=True)
class Boolean:
    """True or False (a numpy bool too)."""

    def accepts(self, value: Any) -> bool:
        return _is_bool(value)

    def describe(self) -> str:
        return "a bool"

    def invalid(self) -> Any:
        return "yes"


@dataclass(frozen=True)
class OneOf:
    """One of a few listed values."""

    options: tuple

    def accepts(self, value: Any) -> bool:
        return not _is_bool(value) and value in self.options

    def describe(self) -> str:
        return f"one of {', '.join(map(repr, self.options))}"

    def invalid(self) -> Any:
        return object()


@dataclass(frozen=True)
class TupleOf:
    """A sequence (tuple, list or 1-D array) of ``length`` values, each accepted by ``item``."""

    item: Constraint
    length: int

    def accepts(self, value: Any) -> bool:
        if not isinstance(value, tuple | list | np.ndarray) or np.ndim(value) != 1 or len(value) != self.length:
            return False
        return all(self.item.accepts(v.item() if isinstance(v, np.generic) else v) for v in value)

    def describe(self) -> str:
        return f"{self.length} values, each {self.item.describe()}"

    def invalid(self) -> Any:
        return (self.item.invalid(),) * self.length


@dataclass(frozen=True)
class Optional:
    """None, or a value accepted by ``item``."""

    item: Constraint

    def accepts(self, value: Any) -> bool:
        return value is None or self.item.accepts(value)

    def describe(self) -> str:
        return f"None or {self.item.describe()}"

    def invalid(self) -> Any:
        return self.item.invalid()


def check_parameters(obj: Any) -> None:
    """ValueError naming the first parameter of ``obj`` that its class's constraints reject."""
    for name, constraint in type(obj).parameter_constraints().items():
        value = getattr(obj, name)
        if not constraint.accepts(value):
            raise ValueError(f"{type(obj).__name__}: parameter {name}={value!r} must be {constraint.describe()}")


class Validated:
    """Mixin of the estimator dataclasses: checks the parameters against the declared table."""

    PARAMETER_CONSTRAINTS: ClassVar[dict[str, Constraint]] = {}

    def __post_init__(self) -> None:
        check_parameters(self)

    @classmethod
    def parameter_constraints(cls) -> dict[str, Constraint]:
        """The constraint of every parameter, the tables of the bases merged (subclasses win)."""
        table: dict[str, Constraint] = {}
        for klass in reversed(cls.__mro__):
            table.update(vars(klass).get("PARAMETER_CONSTRAINTS", {}))
        return table
