"""Validation helpers for every file dlcc reads (robots, scenarios, URDFs, CSVs, run folders).

Every check raises :class:`dlcc.errors.InputError` naming the file, the field, the value and
the rule, so a typo or a wrong number never passes silently. Files are opened only when they
are regular files below a size cap, and read as strict UTF-8; TOML number fields take TOML
numbers only (no strings, no booleans); text numbers (CSV cells, URDF attributes) are plain
ASCII decimals.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
import sys
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.errors import InputError
from dlcc.records import fields_equal

MAX_TOML_BYTES = 1 << 20  # 1 MiB: a robot or scenario file is a few KiB
MAX_JSON_BYTES = 16 << 20  # a run's summary.json
MAX_URDF_BYTES = 16 << 20
MAX_CSV_BYTES = 256 << 20  # a measured joint log: about 3 million rows
MAX_TOML_DEPTH = 32  # nesting of tables and arrays: dlcc's files need 5 or so

# A plain decimal: ASCII digits, optional sign, point and exponent (no "_", no "nan"/"inf",
# no non-ASCII digits or spaces, which Python's float() would all accept).
DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def path_exists(path: str | Path) -> bool:
    """True if path names an existing file system entry (False for unusable names)."""
    try:
        return Path(path).exists()
    except (OSError, ValueError):  # a name too long, or with a NUL byte
        return False


def read_bytes(path: str | Path, max_bytes: int) -> bytes:
    """The content of a regular file of at most max_bytes bytes, or an InputError."""
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it.
        handle = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InputError(path, "<file>", str(path), "file does not exist") from None
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InputError(path, "<file>", str(path), f"cannot be opened ({reason})") from None
    info = os.fstat(handle)
    if not stat.S_ISREG(info.st_mode):
        os.close(handle)
        raise InputError(path, "<file>", str(path), "is a directory, not a file"
                         if stat.S_ISDIR(info.st_mode) else
                         "not a regular file (devices, FIFOs and sockets are not read)")
    with os.fdopen(handle, "rb") as stream:
        data = stream.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise InputError(path, "<file>", str(path),
                         f"larger than the {max_bytes} bytes allowed for this kind of file")
    return data


def read_text(path: str | Path, max_bytes: int) -> str:
    """A regular file's content as strict UTF-8 text (at most max_bytes bytes)."""
    data = read_bytes(path, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(path, f"line {line}", data[exc.start:exc.end],
                         "not valid UTF-8 text") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning syntax errors into an InputError (see parse_toml)."""
    return parse_toml(read_text(path, MAX_TOML_BYTES), path)


def parse_toml(text: str, source: str | Path) -> dict[str, Any]:
    """A TOML document, bounded as dlcc's files need: tables and arrays at most
    MAX_TOML_DEPTH deep, integers within 64 bits (TOML's range), or an InputError."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "<file>", str(source), f"not valid TOML ({exc})") from None
    except RecursionError:
        raise _too_deep(source, "<file>") from None
    except ValueError as exc:  # an integer of thousands of digits (Python's int limit)
        raise InputError(source, "<file>", str(source), f"not valid TOML ({exc}); integers "
                         "must fit in 64 bits") from None
    check_toml_tree(data, source)
    return data


def _too_deep(source: str | Path, field: str) -> InputError:
    return InputError(source, field, "...", f"arrays or tables nested too deeply (at most "
                      f"{MAX_TOML_DEPTH} levels)")


def check_toml_tree(data: Any, source: str | Path) -> None:
    """Refuse nesting deeper than MAX_TOML_DEPTH and integers beyond 64 bits (walked without
    recursion, so a 10,000-level document is refused, not a RecursionError)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, where, depth = stack.pop()
        if depth > MAX_TOML_DEPTH:
            raise _too_deep(source, where[:200] or "<root>")
        if isinstance(value, dict):
            stack += [(v, f"{where}.{k}" if where else str(k), depth + 1)
                      for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value)]
        elif isinstance(value, int) and not isinstance(value, bool) \
                and not -(2**63) <= value < 2**63:
            raise InputError(source, where or "<root>", f"an integer of {len(str(abs(value)))}"
                             " digits", "integers must fit in 64 bits (TOML's range)")


def parse_decimal(source: str | Path, field: str, text: str) -> float:
    """A finite number written as a plain ASCII decimal (surrounding spaces allowed)."""
    stripped = text.strip(" \t\r\n")
    if not DECIMAL.fullmatch(stripped):
        raise InputError(source, field, text, "must be a plain decimal number (ASCII digits, "
                         "optional sign, decimal point and exponent)")
    value = float(stripped)
    if not math.isfinite(value):
        raise InputError(source, field, text, "must be finite")
    return value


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


_PATH_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")  # TOML bare keys


def split_path(path: str, source: str | Path = "override") -> list[str | int]:
    """A dotted parameter path as keys and list indices: "links[4].armature" ->
    ["links", 4, "armature"]; InputError naming the path when it is malformed."""
    parts: list[str | int] = []
    for piece in path.split("."):
        match = _PATH_PART.match(piece.strip())
        if match is None:
            raise InputError(source, "path", path, "must be dotted names with optional [index], "
                             "e.g. controller.natural_frequency or links[4].armature")
        parts.append(match.group(1))
        parts += [int(index) for index in re.findall(r"\[(\d+)\]", match.group(2))]
    return parts


def apply_overrides(data: dict, overrides, source: str | Path) -> dict:
    """A copy of a raw TOML table with each dotted path set (missing tables are created; a
    value of None removes the key). Indices address array-of-table rows: links[4].mass."""
    import copy

    data = copy.deepcopy(data)
    for path, value in overrides.items():
        parts = split_path(path, source)
        container = data
        for depth, part in enumerate(parts[:-1]):
            where = _show_path(parts[:depth + 1])
            if isinstance(part, int):
                if not isinstance(container, list) or not 0 <= part < len(container):
                    size = len(container) if isinstance(container, list) else 0
                    raise InputError(source, where, path, f"has no row {part} (it has {size})")
                container = container[part]
            else:
                if isinstance(container, list):
                    raise _needs_row(source, parts[:depth], path)
                if not isinstance(container, dict):
                    raise InputError(source, where, container, "is not a table")
                container = container.setdefault(part, {})
            if not isinstance(container, dict | list):
                raise InputError(source, where, container,
                                 f"is not a table, so it has no key '{parts[depth + 1]}'")
        last = parts[-1]
        if isinstance(container, list) and not isinstance(last, int):
            raise _needs_row(source, parts[:-1], path)
        if isinstance(last, int):
            if not isinstance(container, list) or not 0 <= last < len(container):
                raise InputError(source, _show_path(parts), path, "names no existing element")
            container[last] = value
        elif value is None:
            container.pop(last, None)
        else:
            container[last] = value
    return data


def _needs_row(source: str | Path, parts: list[str | int], path: str) -> InputError:
    """A path that goes into an array without naming a row (links.mass for links[0].mass)."""
    where = _show_path(parts)
    return InputError(source, where, path, f"is an array; name a row by its index, e.g. "
                      f"{where}[0]{path[path.find(where) + len(where):] if where in path else ''}")


def _show_path(parts: list[str | int]) -> str:
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


def bundled_descriptions(package: str) -> dict[str, str]:
    """The .toml files bundled in a data package ("dlcc.scenarios") by name, with their
    one-line descriptions."""
    found = {}
    for entry in sorted(resources.files(package).iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            with resources.as_file(entry) as path:
                found[entry.name[:-5]] = str(read_toml(path).get("description", ""))
    return found


def resolve_bundled(package: str, kind: str, name_or_path: str | Path) -> Path:
    """The path of a bundled `kind` ("scenario", "study") by name, or of a file given by path
    (which read_toml then checks)."""
    candidate = Path(name_or_path)
    if str(name_or_path) and (candidate.suffix == ".toml" or path_exists(candidate)):
        return candidate
    names = sorted(bundled_descriptions(package))
    if str(name_or_path) not in names:
        raise InputError(kind, "name", str(name_or_path), f"not a bundled {kind} "
                         f"({', '.join(names)}) nor an existing .toml file")
    with resources.as_file(resources.files(package) / f"{name_or_path}.toml") as path:
        return Path(path)


# Joint logs: a CSV with a header naming t_s (s, strictly increasing) and q1_rad ... (rad);
# other columns are ignored (a dlcc timeseries.csv is one). Measured data and joint tables.
TIME_COLUMN = "t_s"


def joint_columns(dof: int) -> tuple[str, ...]:
    """The joint-angle columns of a log for a dof-joint arm: q1_rad ... q{dof}_rad."""
    return tuple(f"q{j}_rad" for j in range(1, dof + 1))


def rate_columns(dof: int) -> tuple[str, ...]:
    """The optional speed and acceleration columns of a joint table: qd1_rad_s ...,
    qdd1_rad_s2 ..."""
    return (tuple(f"qd{j}_rad_s" for j in range(1, dof + 1))
            + tuple(f"qdd{j}_rad_s2" for j in range(1, dof + 1)))


@dataclass(frozen=True, eq=False)
class JointLog:
    """Joint angles q (N, dof) rad at times t (N,) s; with rates, speeds qd (rad/s) and
    accelerations qdd (rad/s^2) where the file has every rate column (else None)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None

    __eq__ = fields_equal


def load_joint_log(path: str | Path, dof: int = 6, rates: bool = False,
                   exact: bool = False) -> JointLog:
    """Read a measured (or simulated) joint-angle CSV of a dof-joint arm; errors name the line
    and column. With rates, also the speed and acceleration columns (`rate_columns`) if the
    header names every one of them. With `exact` (a run's own time series) a column of a joint
    beyond dof is refused: the log is of another arm."""
    path = Path(path)
    rows = csv.reader(io.StringIO(read_text(path, MAX_CSV_BYTES), newline=""))
    try:
        return _parse_joint_log(path, rows, joint_columns(dof),
                                rate_columns(dof) if rates else (), exact)
    except csv.Error as exc:
        raise InputError(path, f"line {rows.line_num}", "", f"not valid CSV ({exc})") from None


def _parse_joint_log(path: Path, rows, joints: tuple[str, ...],
                     optional: tuple[str, ...] = (), exact: bool = False) -> JointLog:
    header = next(rows, None)
    if header is None:
        raise InputError(path, "line 1", "", "empty file: needs a header line naming "
                         f"{TIME_COLUMN}, {', '.join(joints)}")
    header = [name.strip() for name in header]
    missing = [c for c in (TIME_COLUMN, *joints) if c not in header]
    if missing:
        raise InputError(path, "line 1 (header)", ",".join(header),
                         f"missing column {missing[0]} (needs {TIME_COLUMN}, "
                         f"{', '.join(joints)})")
    beyond = f"q{len(joints) + 1}_rad"
    if exact and beyond in header:
        raise InputError(path, "line 1 (header)", beyond, f"a column of joint "
                         f"{len(joints) + 1}, but the run's robot has {len(joints)} joints: "
                         "the time series is of another arm than its summary names")
    extra = optional if optional and all(c in header for c in optional) else ()
    wanted = [header.index(c) for c in (TIME_COLUMN, *joints, *extra)]
    values = []
    for row in rows:
        line = rows.line_num
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(path, f"line {line}", ",".join(row),
                             f"has {len(row)} cells, the header has {len(header)}")
        record = [parse_decimal(path, f"line {line}, column {header[index]}", row[index])
                  for index in wanted]
        if values and record[0] <= values[-1][0]:
            raise InputError(path, f"line {line}, column {TIME_COLUMN}", record[0],
                             f"time must increase (previous row: {values[-1][0]})")
        values.append(record)
    if len(values) < 2:
        raise InputError(path, "rows", len(values), "needs at least two data rows")
    data = np.array(values)
    dof = len(joints)
    if not extra:
        return JointLog(t=data[:, 0], q=data[:, 1:1 + dof])
    return JointLog(t=data[:, 0], q=data[:, 1:1 + dof], qd=data[:, 1 + dof:1 + 2 * dof],
                    qdd=data[:, 1 + 2 * dof:])
