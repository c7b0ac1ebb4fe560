"""Checking values read from a file: a TOML table's keys (unknown ones refused), numbers with
bounds, arrays of a shape, search intervals and tolerances; each failure an InputError naming
the file, the field, the value and the rule."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.errors import InputError


class Table:
    """A TOML table being validated: tracks which keys were read to refuse unknown ones."""

    def __init__(self, data: Any, source: str | Path, prefix: str = ""):
        if not isinstance(data, dict):
            raise InputError(source, prefix or "<root>", data, "must be a table")
        self.data = data
        self.source = str(source)
        self.prefix = prefix
        self._allowed: set[str] = set()

    def name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, value: object, rule: str) -> InputError:
        return InputError(self.source, self.name(key), value, rule)

    def has(self, key: str) -> bool:
        self._allowed.add(key)
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self._allowed.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(key, None, "is required")
            return default
        return self.data[key]

    def sub(self, key: str, required: bool = True) -> Table | None:
        value = self.raw(key, ... if required else None)
        if value is None:
            return None
        return Table(value, self.source, self.name(key))

    def subs(self, key: str) -> list[Table]:
        value = self.raw(key)
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, value, "must be an array of tables ([[...]])")
        return [Table(v, self.source, f"{self.name(key)}[{i}]") for i, v in enumerate(value)]

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, value, "must be a string")
        if choices is not None and value not in choices:
            raise self.error(key, value, f"must be one of {', '.join(choices)}")
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "must be true or false")
        return value

    def number(
        self,
        key: str,
        default: Any = ...,
        *,
        minimum: float | None = None,
        exclusive_minimum: float | None = None,
        maximum: float | None = None,
    ) -> float:
        value = self.raw(key, default)
        return check_number(self.source, self.name(key), value, minimum, exclusive_minimum, maximum)

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "must be a whole number")
        if minimum is not None and value < minimum:
            raise self.error(key, value, f"must be >= {minimum}")
        if maximum is not None and value > maximum:
            raise self.error(key, value, f"must be <= {maximum}")
        return value

    def array(self, key: str, shape: tuple[int, ...], default: Any = ...) -> np.ndarray:
        value = self.raw(key, default)
        return check_array(self.source, self.name(key), value, shape)

    def unread(self) -> list[str]:
        """The keys of the table that no reader has asked for yet, sorted."""
        return sorted(set(self.data) - self._allowed)

    def finish(self) -> None:
        """Refuse keys that no reader asked for (a misspelled key must not pass silently)."""
        unknown = self.unread()
        if unknown:
            allowed = ", ".join(sorted(self._allowed)) or "none"
            raise InputError(
                self.source, self.name(unknown[0]), self.data[unknown[0]],
                f"unknown key (allowed here: {allowed})",
            )


def is_number(value: Any) -> bool:
    """True for a real number (TOML int or float, or a numpy scalar); False for a bool."""
    return (not isinstance(value, bool | np.bool_)
            and isinstance(value, int | float | np.integer | np.floating))


def check_number(
    source: str,
    field: str,
    value: Any,
    minimum: float | None = None,
    exclusive_minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """Return value as a finite float within the given bounds, or raise InputError."""
    if not is_number(value):
        raise InputError(source, field, value, "must be a number")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        value = math.copysign(math.inf, value)
    if not math.isfinite(value):
        raise InputError(source, field, value, "must be finite")
    if minimum is not None and value < minimum:
        raise InputError(source, field, value, f"must be >= {minimum}")
    if exclusive_minimum is not None and value <= exclusive_minimum:
        raise InputError(source, field, value, f"must be > {exclusive_minimum}")
    if maximum is not None and value > maximum:
        raise InputError(source, field, value, f"must be <= {maximum}")
    return value


def check_interval(source: str | Path, low_field: str, low: Any, high_field: str,
                   high: Any) -> tuple[float, float]:
    """(low, high) as finite floats with low < high and a finite width high - low (so a
    search or a draw over it never overflows), or an InputError naming the bad end."""
    low = check_number(str(source), low_field, low)
    high = check_number(str(source), high_field, high, exclusive_minimum=low)
    if not math.isfinite(high - low):
        raise InputError(source, high_field, high, f"the width {high_field} - {low_field} "
                         f"overflows (low {low:g}); at most {sys.float_info.max:g} wide")
    return low, high


MAX_BISECTION_STEPS = 200  # halvings of a search interval: float64 resolves about 60


def check_tolerance(source: str | Path, field: str, tolerance: Any, low: float,
                    high: float) -> float:
    """A bisection tolerance (> 0, finite) that the float spacing of [low, high] resolves:
    at least 4 units in the last place of its larger end, so every midpoint is a new number
    and the search ends after at most log2((high - low) / tolerance) halvings."""
    tolerance = check_number(str(source), field, tolerance, exclusive_minimum=0.0)
    smallest = 4.0 * math.ulp(max(abs(low), abs(high)))
    if tolerance < smallest:
        raise InputError(source, field, tolerance, f"below the float spacing of the interval "
                         f"[{low:g}, {high:g}]; must be >= {smallest:.3g}")
    return tolerance


def bisection_steps(low: float, high: float, tolerance: float) -> int:
    """The most halvings a bisection of [low, high] to tolerance can take (its loop bound)."""
    ratio = max(1.0, (high - low) / tolerance)  # a tolerance wider than the interval: 1 step
    return min(MAX_BISECTION_STEPS, 2 + max(1, math.ceil(math.log2(ratio))))


def _shape_error(source: str, field: str, value: Any, shape: tuple[int, ...]) -> InputError:
    wanted = " x ".join("N" if s == -1 else str(s) for s in shape)
    return InputError(source, field, value, f"must have {wanted} numbers")


def _check_nested(source: str, field: str, value: Any, item: Any,
                  shape: tuple[int, ...], depth: int = 0) -> None:
    """Walk nested lists exactly len(shape) deep: every leaf a number, every length as asked."""
    if depth == len(shape):
        if not is_number(item):
            raise InputError(source, field, value,
                             f"must be an array of numbers ({item!r} is not a number)")
        return
    if not isinstance(item, list | tuple) or shape[depth] not in (-1, len(item)):
        raise _shape_error(source, field, value, shape)  # the whole shape: "3 x 3 numbers"
    for element in item:
        _check_nested(source, field, value, element, shape, depth + 1)


def check_array(source: str, field: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Return value as a finite float array of the given shape (-1 = any length)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise InputError(source, field, value, "must be an array of numbers")
        if value.ndim != len(shape) or any(
                want not in (-1, got) for want, got in zip(shape, value.shape, strict=True)):
            raise _shape_error(source, field, value, shape)
    else:
        _check_nested(source, field, value, value, shape)
    try:
        array = np.array(value, dtype=float)
    except OverflowError:  # an integer beyond the float range
        raise InputError(source, field, value, "must be finite numbers") from None
    if not np.all(np.isfinite(array)):
        raise InputError(source, field, value, "must be finite numbers")
    return array
