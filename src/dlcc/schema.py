"""Validation helpers for the TOML data files (robots, scenarios).

Every check raises :class:`dlcc.errors.InputError` naming the file, the field, the
value and the rule, so a typo or a wrong number never passes silently.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.errors import InputError


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning syntax errors into an InputError."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise InputError(path, "<file>", str(path), "file does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, "<file>", str(path), f"not valid TOML ({exc})") from None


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

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "must be a whole number")
        if minimum is not None and value < minimum:
            raise self.error(key, value, f"must be >= {minimum}")
        return value

    def array(self, key: str, shape: tuple[int, ...], default: Any = ...) -> np.ndarray:
        value = self.raw(key, default)
        return check_array(self.source, self.name(key), value, shape)

    def finish(self) -> None:
        """Refuse keys that no reader asked for (a misspelled key must not pass silently)."""
        unknown = sorted(set(self.data) - self._allowed)
        if unknown:
            allowed = ", ".join(sorted(self._allowed)) or "none"
            raise InputError(
                self.source, self.name(unknown[0]), self.data[unknown[0]],
                f"unknown key (allowed here: {allowed})",
            )


def check_number(
    source: str,
    field: str,
    value: Any,
    minimum: float | None = None,
    exclusive_minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """Return value as a finite float within the given bounds, or raise InputError."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(source, field, value, "must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(source, field, value, "must be finite")
    if minimum is not None and value < minimum:
        raise InputError(source, field, value, f"must be >= {minimum}")
    if exclusive_minimum is not None and value <= exclusive_minimum:
        raise InputError(source, field, value, f"must be > {exclusive_minimum}")
    if maximum is not None and value > maximum:
        raise InputError(source, field, value, f"must be <= {maximum}")
    return value


def check_array(source: str, field: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Return value as a finite float array of the given shape (-1 = any length)."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(source, field, value, "must be an array of numbers") from None
    if isinstance(value, str) or array.ndim != len(shape) or any(
        want not in (-1, got) for want, got in zip(shape, array.shape, strict=True)
    ):
        wanted = " x ".join("N" if s == -1 else str(s) for s in shape)
        raise InputError(source, field, value, f"must have {wanted} numbers")
    if not np.all(np.isfinite(array)):
        raise InputError(source, field, value, "must be finite numbers")
    return array
