"""Values and records: immutable spec dataclasses (`value_type`, `FrozenDict`), equality of
results that hold arrays (`fields_equal`), and reading back the JSON records results write."""

from __future__ import annotations

import dataclasses

import numpy as np


def json_float(value) -> float | None:
    """A float as dlcc's JSON files hold it: "inf"/"-inf"/"nan" strings back to floats; null
    stays None (NaN is written as null, and optional fields are null when absent)."""
    if isinstance(value, str):
        return float(value)
    return value


def fields_equal(a, b) -> bool:
    """Equality of two dataclass instances of one type whose fields may hold numpy arrays
    (compared exactly, shape and values; dataclass __eq__ cannot compare arrays); fields
    declared with compare=False (provenance, not content) are left out."""
    if type(a) is not type(b):
        return NotImplemented
    for field in dataclasses.fields(a):
        if not field.compare:
            continue
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (isinstance(x, np.ndarray) and isinstance(y, np.ndarray)
                    and x.shape == y.shape and np.array_equal(x, y)):
                return False
        elif not _same(x, y):
            return False
    return True


def _same(x, y) -> bool:
    """x == y, with NaN equal to NaN (a record's "no number here"), also inside tuples."""
    if isinstance(x, float) and isinstance(y, float) and x != x and y != y:
        return True
    if isinstance(x, tuple) and isinstance(y, tuple):
        return len(x) == len(y) and all(_same(a, b) for a, b in zip(x, y, strict=True))
    return x == y


class FrozenDict(dict):
    """A dict that refuses changes (for mappings held by immutable specs); pickles and writes
    to JSON as a dict."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("this mapping belongs to an immutable spec: copy it to change it")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse
    __ior__ = _refuse

    def __reduce__(self):
        return FrozenDict, (dict(self),)

    def __hash__(self) -> int:
        return hash(tuple(sorted((key, _hashable(value)) for key, value in self.items())))


def _hashable(value):
    if isinstance(value, np.ndarray):
        return value.shape, value.dtype.str, (value + 0).tobytes()  # + 0: -0.0 hashes as 0.0
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, float) and value != value:
        return "nan"  # NaN compares equal in records (_same), so it must hash alike
    if isinstance(value, dict):
        return tuple(sorted((key, _hashable(v)) for key, v in value.items()))
    return value


def value_type(cls):
    """Make a (then) frozen dataclass a value: its arrays become read-only copies and its
    mappings FrozenDicts when built, equality compares contents (arrays exactly), and equal
    values hash equal. Apply it below @dataclass(frozen=True)."""
    own = cls.__dict__.get("__post_init__")

    def __post_init__(self) -> None:
        if own is not None:
            own(self)
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                frozen = np.array(value)  # a copy: no writable view of it stays elsewhere
                frozen.setflags(write=False)
                object.__setattr__(self, field.name, frozen)
            elif isinstance(value, dict) and not isinstance(value, FrozenDict):
                object.__setattr__(self, field.name, FrozenDict(value))

    def __hash__(self) -> int:
        return hash(tuple(_hashable(getattr(self, f.name)) for f in dataclasses.fields(self)
                          if f.compare))

    cls.__post_init__ = __post_init__
    cls.__eq__ = fields_equal
    cls.__hash__ = __hash__
    return cls
