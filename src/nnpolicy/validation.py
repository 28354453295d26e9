"""Checks on every number and field that comes from outside: declared once, applied everywhere.

A ``Field`` says what one value must be (a whole number, a finite number, a string from a
list, ...); ``check_fields`` applies a table of them to a mapping and gathers every problem
into one message that names where the values came from, so that a config object, a CLI flag
and a field of a file read from disk are all held to the same rule.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from nnpolicy.errors import NNPolicyError

BIG = 10**9
"""A generous upper bound for counts (iterations, episodes, steps): past it, a typo."""


@dataclass(frozen=True)
class Field:
    """What one value must be."""

    kind: str
    """int (whole number), float (finite number), str, bool, dict or list."""
    minimum: float | None = None
    maximum: float | None = None
    above: float | None = None
    """Strict lower bound (the value must be greater)."""
    below: float | None = None
    """Strict upper bound (the value must be smaller)."""
    choices: tuple[str, ...] | None = None
    optional: bool = False
    """None is allowed."""

    def problem(self, value: Any) -> str | None:
        """What is wrong with ``value``, or None."""
        if value is None:
            return None if self.optional else "is required"
        if self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                return f"must be a whole number, got {value!r}"
        elif self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                return f"must be a number, got {value!r}"
            if not math.isfinite(float(value)):
                return f"must be a finite number, got {value!r}"
        elif self.kind == "str":
            if not isinstance(value, str):
                return f"must be a string, got {value!r}"
            if self.choices is not None and value not in self.choices:
                return f"must be one of {', '.join(self.choices)}, got {value!r}"
            return None
        elif self.kind == "bool":
            return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
        elif self.kind == "dict":
            return None if isinstance(value, dict) else f"must be an object, got {value!r}"
        elif self.kind == "list":
            return None if isinstance(value, list) else f"must be a list, got {value!r}"
        else:  # pragma: no cover - a mistake in a table, not in input
            raise ValueError(f"unknown field kind {self.kind!r}")
        number = float(value)
        if self.minimum is not None and number < self.minimum:
            return f"must be >= {_show(self.minimum)}, got {value!r}"
        if self.maximum is not None and number > self.maximum:
            return f"must be <= {_show(self.maximum)}, got {value!r}"
        if self.above is not None and number <= self.above:
            return f"must be > {_show(self.above)}, got {value!r}"
        if self.below is not None and number >= self.below:
            return f"must be < {_show(self.below)}, got {value!r}"
        return None


def _show(bound: float) -> str:
    return f"{int(bound):,}" if float(bound).is_integer() else str(bound)


COUNT = Field("int", minimum=0, maximum=BIG)
POSITIVE = Field("int", minimum=1, maximum=BIG)
PROBABILITY = Field("float", minimum=0.0, below=1.0)


def field_problems(values: Mapping[str, Any], fields: Mapping[str, Field]) -> list[str]:
    """One line per field of ``fields`` that ``values`` lacks or gets wrong."""
    problems = []
    for name, rule in fields.items():
        if name not in values:
            if not rule.optional:
                problems.append(f"{name} is missing")
            continue
        problem = rule.problem(values[name])
        if problem is not None:
            problems.append(f"{name} {problem}")
    return problems


def check_fields(values: Any, fields: Mapping[str, Field], where: str) -> None:
    """Raise ``NNPolicyError`` naming ``where`` and every wrong field, if any."""
    if not isinstance(values, Mapping):
        raise NNPolicyError(f"{where} must be a JSON object, got {type(values).__name__}")
    problems = field_problems(values, fields)
    if problems:
        raise NNPolicyError(f"{where}: " + "; ".join(problems))


def check_value(value: Any, rule: Field, name: str) -> None:
    """Raise ``NNPolicyError`` if ``value`` breaks ``rule`` (``name`` says what it is)."""
    problem = rule.problem(value)
    if problem is not None:
        raise NNPolicyError(f"{name} {problem}")
