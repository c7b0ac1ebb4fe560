"""Reading dlcc's input files safely: regular files below a size cap, strict UTF-8, TOML
bounded in depth and integer range, plain ASCII decimals (every failure an InputError)."""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from dlcc.errors import InputError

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


def file_digest(path: str | Path, max_bytes: int) -> bytes | None:
    """SHA-256 of a regular file's bytes (at most max_bytes), what names a parse of it in a
    cache; None where no file is there (a name that a later file may take); InputError where
    one is there and cannot be read."""
    import hashlib

    if not path_exists(path):
        return None
    return hashlib.sha256(read_bytes(path, max_bytes)).digest()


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


def toml_value(value: Any) -> str:
    """A value as TOML text (what parse_toml reads back equal): a string as a basic string, a
    float with its shortest exact digits (inf, -inf and nan as TOML spells them; JSON cannot),
    a list as an array, a dict as an inline table."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # 'inf', '-inf', 'nan' are TOML floats
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_string(str(key))} = {toml_value(item)}"
                                for key, item in value.items()) + " }"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def _toml_string(text: str) -> str:
    """A TOML basic string: quote and backslash escaped, control characters (U+0000-U+001F,
    U+007F, which TOML refuses raw) as \\uXXXX, every other character as itself (JSON's
    surrogate-pair escapes of characters beyond U+FFFF are not TOML)."""
    out = []
    for char in text:
        if char in '"\\':
            out.append("\\" + char)
        elif char < " " or char == "\x7f":
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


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
        elif (isinstance(value, int) and not isinstance(value, bool)
                and not -(2**63) <= value < 2**63):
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
