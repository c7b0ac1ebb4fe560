"""Outcomes of runs and searches as enums (str-valued: they read and write as their text)."""

from __future__ import annotations

from enum import StrEnum


class RunStatus(StrEnum):
    """How a closed-loop simulation ended."""

    OK = "ok"
    DIVERGED = "diverged"  # non-finite state or a joint speed beyond the runaway limit


class SearchStatus(StrEnum):
    """How a capacity search (or one constraint of it) ended."""

    FOUND = "found"  # the capacity passes and one resolution more fails
    ZERO = "zero"  # fails even unloaded
    ABOVE_CEILING = "above-ceiling"  # passes up to the search ceiling
    INTERRUPTED = "interrupted"  # Ctrl-C before it was known
