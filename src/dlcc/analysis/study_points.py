"""The points of a study: the grid's combinations and the sensitivity's sides in their
deterministic order, and Monte Carlo samples drawn one at a time from a generator seeded by
(seed, index, attempt), so a point never depends on the order, executor or worker count."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from dlcc.analysis.study_values import Parameter, StudyPoint, StudySpec


def study_points(spec: StudySpec) -> list[StudyPoint]:
    """The grid or sensitivity points of a study, in their deterministic order (Monte Carlo
    points are drawn one at a time by `monte_carlo_point`)."""
    if spec.kind == "grid":
        return [_point(spec, i, numbers)
                for i, numbers in enumerate(itertools.product(*(p.values
                                                                for p in spec.parameters)))]
    if spec.kind == "sensitivity":
        points = []
        for j, parameter in enumerate(spec.parameters):
            for side, number in (("low", _side(spec, parameter, -1)),
                                 ("high", _side(spec, parameter, +1))):
                numbers = [p.neutral for p in spec.parameters]
                numbers[j] = number
                point = _point(spec, len(points), numbers, varied=f"{parameter.name} {side}")
                own = {path: point.overrides[path] for path in parameter.paths}
                points.append(replace(point, overrides=own))  # the others stay as filed
        return points
    return [monte_carlo_point(spec, i, 0) for i in range(spec.samples)]


def _side(spec: StudySpec, parameter: Parameter, sign: int) -> float:
    if parameter.low is not None:
        return parameter.low if sign < 0 else parameter.high
    if parameter.spread == "factor":
        return 1.0 + sign * spec.change
    return sign * spec.change  # offset


def _point(spec: StudySpec, index: int, numbers, varied: str = "") -> StudyPoint:
    overrides, flat = {}, []
    for parameter, number in zip(spec.parameters, numbers, strict=True):
        if isinstance(number, float) and np.isnan(number):  # nominal, spread "value" array
            flat.append(number)
            continue
        for path in parameter.paths:
            overrides[path] = parameter.apply(number, overrides.get(path))
        flat += list(np.ravel(number)) if parameter.elementwise else [float(number)]
    return StudyPoint(index=index, numbers=tuple(float(v) for v in flat), overrides=overrides,
                      varied=varied)


def monte_carlo_point(spec: StudySpec, index: int, attempt: int) -> StudyPoint:
    """Sample `index` of a Monte Carlo study, draw `attempt` (0 first, then redraws)."""
    rng = np.random.default_rng([spec.seed, index, attempt])
    numbers = []
    for parameter in spec.parameters:
        shape = parameter.nominal.shape if parameter.elementwise else ()
        if parameter.distribution == "uniform":
            number = rng.uniform(parameter.low, parameter.high, shape)
        else:
            number = rng.normal(parameter.mean, parameter.std, shape)
        numbers.append(number if parameter.elementwise else float(number))
    return _point(spec, index, numbers)
