"""A study as values: its parameters (Parameter: paths, spread, values or distribution),
the study (StudySpec) and one point of it (StudyPoint), and how a number becomes the value
at a path (apply_spread). Read from a study file by dlcc.analysis.study_spec."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dlcc.records import value_type
from dlcc.simulation.scenario import (
    load_scenario,
)

KINDS = ("grid", "monte-carlo", "sensitivity", "motor-sizing")
COMPUTES = ("capacity", "simulation")  # a DLCC search per point, or one simulation's metrics
SPREADS = ("value", "factor", "offset")
DISTRIBUTIONS = ("uniform", "normal")
VECTOR_MODES = ("together", "elementwise")
INVALID_POLICIES = ("redraw", "report")  # a physically invalid Monte Carlo sample
MAX_POINTS = 100_000
MAX_PARAMETERS = 1000
MAX_REDRAWS = 1000
MAX_NEAREST = 4  # valid paths suggested for a misspelled one
NEUTRAL = {"factor": 1.0, "offset": 0.0}  # the number that leaves the nominal value as filed


def apply_spread(spread: str, nominal: np.ndarray | None, number: float | np.ndarray,
                 base: Any = None, direction: np.ndarray | None = None) -> Any:
    """The value a number sets at a path holding `nominal` (a TOML-like value): the number
    itself (spread "value", spread over an array's shape), times the nominal ("factor"), or
    added to it ("offset", along `direction` for a vector; to `base` when another offset
    already moved the path)."""
    if spread == "value":
        if nominal is not None and nominal.ndim > 0:
            return np.broadcast_to(np.asarray(number, float), nominal.shape).tolist()
        return number.tolist() if isinstance(number, np.ndarray) else number
    with np.errstate(over="ignore"):  # an overflow is inf, which the loader then refuses
        if spread == "factor":
            value = nominal * number
        else:
            start = nominal if base is None else np.asarray(base, float)
            value = start + (number if direction is None else number * direction)
    return value.tolist() if value.ndim > 0 else float(value)


@dataclass(frozen=True)
@value_type
class Parameter:
    """One varied quantity: the paths it sets (linked paths get the same value), how its
    numbers apply (spread) and, per study kind, its grid values, distribution or change."""

    name: str  # the column name in points.csv
    paths: tuple[str, ...]
    spread: str = "value"
    nominal: np.ndarray | None = None  # the file's value at paths[0] (None if it has none)
    vector: str = "together"
    values: tuple[float, ...] = ()  # grid
    distribution: str = "uniform"  # monte-carlo
    low: float | None = None  # uniform bounds, or sensitivity's low value
    high: float | None = None
    mean: float | None = None  # normal
    std: float | None = None
    direction: np.ndarray | None = None  # offset spread on a vector: number * direction
    # a categorical grid parameter (e.g. controller.law): its numbers are indices into these
    choices: tuple[str, ...] = ()

    @property
    def elementwise(self) -> bool:
        """Whether every element of an array parameter gets its own number."""
        return self.vector == "elementwise" and self.nominal is not None and self.nominal.ndim > 0

    def columns(self) -> list[str]:
        """The points.csv columns of this parameter's numbers."""
        if not self.elementwise:
            return [self.name]
        return [self.name + "".join(f"[{i}]" for i in index)
                for index in np.ndindex(self.nominal.shape)]

    @property
    def neutral(self) -> float:
        """The number that leaves the file's value as it is (NaN: a "value" spread on an
        array, which no single number names)."""
        if self.spread in NEUTRAL:
            return NEUTRAL[self.spread]
        if self.nominal is not None and self.nominal.ndim == 0:
            return float(self.nominal)
        return float("nan")

    def apply(self, number: float | np.ndarray, base: Any = None) -> Any:
        """The value set at the paths for this parameter's number (a TOML-like value); an
        offset adds to `base` when another offset parameter already moved the same path."""
        if self.choices:
            return self.choices[int(number)]
        return apply_spread(self.spread, self.nominal, number, base, self.direction)


@dataclass(frozen=True)
@value_type
class StudySpec:
    """A validated study file."""

    name: str
    description: str
    kind: str
    compute: str
    scenario: str  # bundled scenario name or resolved path
    parameters: tuple[Parameter, ...]
    fixed: dict[str, Any] = field(default_factory=dict)  # [set]: dotted path -> value
    samples: int = 0  # monte-carlo
    seed: int = 0
    invalid: str = "redraw"
    max_redraws: int = 100
    change: float = 0.1  # sensitivity: default relative change (factor 1 -/+ change)
    sizing: dict[str, Any] = field(default_factory=dict)  # motor-sizing: its arguments
    # a point whose motion starts or ends where cond(J) exceeds this is marked singular
    singularity_condition: float | None = None
    file: str = "<memory>"

    def base_scenario(self):
        """The base scenario with the study's fixed changes (validated)."""
        return load_scenario(self.scenario, dict(self.fixed))

    @property
    def point_count(self) -> int:
        """The number of points the study computes (besides the nominal one)."""
        if self.kind == "grid":
            return math.prod(len(p.values) for p in self.parameters)  # exact, no overflow
        if self.kind == "monte-carlo":
            return self.samples
        if self.kind == "motor-sizing":
            return 0  # one answer, not points
        return 2 * len(self.parameters)

    def columns(self) -> list[str]:
        """The points.csv columns of the varied parameters' numbers."""
        return [c for p in self.parameters for c in p.columns()]

    def labelled(self, numbers: tuple[float, ...]) -> dict[str, float | str]:
        """A point's numbers by column, a categorical parameter's as the choice it names."""
        labels: dict[str, float | str] = {}
        values = iter(numbers)
        for parameter in self.parameters:
            for column in parameter.columns():
                number = next(values)
                labels[column] = (parameter.choices[int(number)] if parameter.choices
                                  else number)
        return labels

    def as_dict(self) -> dict:
        """The spec as JSON-ready data (what study.json records, and --resume compares)."""
        return {
            "name": self.name, "description": self.description, "kind": self.kind,
            "compute": self.compute, "scenario": self.scenario, "set": dict(self.fixed),
            "samples": self.samples, "seed": self.seed, "invalid": self.invalid,
            "max_redraws": self.max_redraws, "change": self.change,
            "singularity_condition": self.singularity_condition, "sizing": dict(self.sizing),
            "file": self.file,
            "parameters": [{
                "name": p.name, "paths": list(p.paths), "spread": p.spread,
                "nominal": None if p.nominal is None else p.nominal.tolist(),
                "vector": p.vector, "values": list(p.values), "distribution": p.distribution,
                "low": p.low, "high": p.high, "mean": p.mean, "std": p.std,
                "direction": None if p.direction is None else p.direction.tolist(),
                "choices": list(p.choices)}
                for p in self.parameters],
        }

    @classmethod
    def from_dict(cls, data: dict) -> StudySpec:
        """The spec back from its `as_dict` record."""
        parameters = tuple(Parameter(**{
            **p, "paths": tuple(p["paths"]), "values": tuple(p["values"]),
            "choices": tuple(p.get("choices", ())),
            "nominal": None if p["nominal"] is None else np.asarray(p["nominal"], float),
            "direction": None if p["direction"] is None else np.asarray(p["direction"], float)})
            for p in data["parameters"])
        return cls(name=data["name"], description=data["description"], kind=data["kind"],
                   compute=data["compute"], scenario=data["scenario"], parameters=parameters,
                   fixed=dict(data["set"]), samples=data["samples"], seed=data["seed"],
                   invalid=data["invalid"], max_redraws=data["max_redraws"],
                   change=data["change"], singularity_condition=data["singularity_condition"],
                   sizing=dict(data.get("sizing", {})), file=data["file"])


@dataclass(frozen=True)
@value_type
class StudyPoint:
    """One point of a study: its index, its parameters' numbers and the changes they make."""

    index: int
    numbers: tuple[float, ...]  # in the order of StudySpec.columns()
    overrides: dict[str, Any]  # dotted path -> value, on top of the study's [set]
    varied: str = ""  # sensitivity: which parameter is off nominal, and how ("low"/"high")
