"""Reading back the JSON records that result types write (see each type's from_dict)."""

from __future__ import annotations


def json_float(value) -> float | None:
    """A float as dlcc's JSON files hold it: "inf"/"-inf"/"nan" strings back to floats; null
    stays None (NaN is written as null, and optional fields are null when absent)."""
    if isinstance(value, str):
        return float(value)
    return value
