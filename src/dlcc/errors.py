"""Exceptions dlcc raises for bad input and for runs that cannot go on."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: names the file, the field, the value and the rule it breaks."""

    def __init__(self, source: str, field: str, value: object, rule: str):
        self.source = str(source)
        self.field = field
        self.value = value
        self.rule = rule
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"{self.source}: field '{field}' = {shown}: {rule}")


class UnreachableError(ValueError):
    """Inverse kinematics found no solution for a target."""


class KernelUnavailable(ImportError):
    """The compiled kernel cannot be used in this environment (the message says why)."""
