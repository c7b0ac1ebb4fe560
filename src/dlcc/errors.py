"""Exceptions dlcc raises for bad input and for runs that cannot go on."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: names the file, the field, the value and the rule it breaks."""

    def __init__(self, source: str, field: str, value: object, rule: str):
        self.source = str(source)
        self.field = field
        self.value = value
        self.rule = rule
        super().__init__(f"{_clip(self.source, 200)}: field '{_clip(field, 200)}' = "
                         f"{_clip(repr(value), 120)}: {rule}")

    def __reduce__(self):
        # rebuilt from its four parts, so it crosses process and Dask boundaries intact
        return InputError, (self.source, self.field, self.value, self.rule)


def _clip(text: str, length: int) -> str:
    """text shortened to length characters (a 5000-character name stays readable)."""
    return text if len(text) <= length else text[:length - 3] + "..."


class UnreachableError(ValueError):
    """Inverse kinematics found no solution for a target."""


class KernelUnavailable(ImportError):
    """The compiled kernel cannot be used in this environment (the message says why)."""


class CompilerUnavailable(KernelUnavailable):
    """Generated code cannot be compiled here: no C compiler, or it failed (the message says)."""
