"""Reading back the JSON records that result types write (see each type's from_dict)."""

from __future__ import annotations


def json_float(value) -> float | None:
    """A float as dlcc's JSON files hold it: "inf"/"-inf"/"nan" strings back to floats; null
    stays None (NaN is written as null, and optional fields are null when absent)."""
    if isinstance(value, str):
        return float(value)
    return value


def fields_equal(a, b) -> bool:
    """Equality of two dataclass instances of one type whose fields may hold numpy arrays
    (compared exactly, shape and values; dataclass __eq__ cannot compare arrays)."""
    import dataclasses

    import numpy as np

    if type(a) is not type(b):
        return NotImplemented
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (isinstance(x, np.ndarray) and isinstance(y, np.ndarray)
                    and x.shape == y.shape and np.array_equal(x, y)):
                return False
        elif x != y:
            return False
    return True
