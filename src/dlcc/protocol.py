"""The protocol every dlcc result type follows, and the shared parts of it.

A result type has `as_dict()` and `from_dict(record)` (its JSON record, provenance included),
`save(folder, plots=True)` and `load(folder)` (the files `dlcc COMMAND` writes; the CLI calls
`save` and nothing else writes result files), `plot(ax=None)` returning the matplotlib Figure
drawn, and, through the `ResultView` mixin here, a short `repr`, a small HTML table for
Jupyter (`_repr_html_`) and `to_pandas()` (one row per simulation, evaluation, point...;
pandas is an optional extra: `pip install 'dlcc[pandas]'`).
"""

from __future__ import annotations

import functools
import html
import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

PANDAS_MISSING = ("to_pandas() needs pandas, an optional dependency of dlcc: "
                  "pip install 'dlcc[pandas]' (or pip install pandas)")


def require_pandas():
    """The pandas module, or an ImportError saying how to install it."""
    try:
        import pandas
    except ImportError:
        raise ImportError(PANDAS_MISSING) from None
    return pandas


def _short(value: Any) -> str:
    """A value for a one-line repr: floats to 4 significant digits, enums as their text."""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    if isinstance(value, tuple | list):
        return "(" + ", ".join(_short(v) for v in value) + ("," if len(value) == 1 else "") + ")"
    if isinstance(value, str):  # StrEnum members too
        return repr(str(value))
    return repr(value)


class ResultView:
    """repr, _repr_html_ and to_pandas from two methods a result type defines: `headline()`
    (the few numbers that say what it found, by name with units) and `rows()` (its table:
    one dict per row, the same keys in every row)."""

    def headline(self) -> dict[str, Any]:
        raise NotImplementedError

    def rows(self) -> list[dict[str, Any]]:
        raise NotImplementedError

    def __repr__(self) -> str:
        items = ", ".join(f"{key}={_short(value)}" for key, value in self.headline().items())
        return f"{type(self).__name__}({items})"

    def _repr_html_(self) -> str:
        cells = "".join(f"<tr><th style='text-align:left'>{html.escape(str(key))}</th>"
                        f"<td style='text-align:left'>{html.escape(_short(value))}</td></tr>"
                        for key, value in self.headline().items())
        return (f"<table><caption style='text-align:left'><b>{type(self).__name__}</b>"
                f"</caption>{cells}</table>")

    def to_pandas(self):
        """The result's table as a pandas DataFrame (see `rows`); needs pandas."""
        pandas = require_pandas()
        return pandas.DataFrame(self.rows())


def plotted(function, *args, ax=None):
    """function(*args) of dlcc.plots, drawn into `ax` when one is given (for figure functions
    of a single axes, which take `ax`); the Figure it returns."""
    if ax is None:
        return function(*args)
    import inspect

    if "ax" not in inspect.signature(function).parameters:
        raise TypeError(f"dlcc.plots.{function.__name__} draws a figure of several axes: "
                        "call plot() without ax")
    return function(*args, ax=ax)


class ProgressBar:
    """A tqdm bar of work done and left (tqdm.auto: a widget in Jupyter, text elsewhere),
    called as progress(done, total) like every dlcc progress callback."""

    def __init__(self, label: str, unit: str = "sim"):
        from tqdm.auto import tqdm

        self.bar = tqdm(desc=label, unit=unit, leave=True)

    def __call__(self, done: int, total: int) -> None:
        self.bar.total = total
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


@contextmanager
def progress_callback(progress, label: str, unit: str = "sim") -> Iterator:
    """The callback an API function reports to: a tqdm bar for progress=True (closed at the
    end), the caller's own callable as it is, None for None or False."""
    if progress is True:
        bar = ProgressBar(label, unit)
        try:
            yield bar
        finally:
            bar.close()
    elif progress is None or progress is False:
        yield None
    elif callable(progress):
        yield progress
    else:
        from dlcc.errors import InputError

        raise InputError(label, "progress", progress,
                         "must be True (a tqdm bar), False, None or a callable(done, total)")


def reports_progress(unit: str = "sim"):
    """Decorate an API function taking `progress`: progress=True shows a tqdm bar (closed
    when the function returns), a callable(done, total) is called as it is."""
    def wrap(function):
        @functools.wraps(function)
        def call(*args, progress=None, **kwargs):
            with progress_callback(progress, function.__name__, unit) as report:
                return function(*args, progress=report, **kwargs)
        return call
    return wrap
