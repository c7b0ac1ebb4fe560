"""A `dlcc simulate` output folder read back into a SimulationResult (for plots, animations).

The folder holds summary.json (headline numbers and metrics) and timeseries.csv (the arrays,
column names with units, as written by dlcc.output); both must be there.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np

from dlcc.errors import InputError
from dlcc.metrics import Metrics
from dlcc.outcomes import RunStatus
from dlcc.runner import SimulationResult

_ARRAYS = (("q", "q{}_rad"), ("qd", "qd{}_rad_s"), ("q_d", "q_d{}_rad"), ("qd_d", "qd_d{}_rad_s"),
           ("tau_command", "tau_cmd{}_nm"), ("tau_applied", "tau_applied{}_nm"),
           ("tau_min", "tau_min{}_nm"), ("tau_max", "tau_max{}_nm"))


def _number(value):
    """JSON numbers as written by dlcc.output ("inf"/"-inf" strings); null stays None (a
    field not computed; dlcc.output also writes NaN as null, which metrics never hold)."""
    if isinstance(value, str) and value in ("inf", "-inf"):
        return float(value)
    if isinstance(value, list):
        return [_number(v) for v in value]
    return value


def load_run(run_dir: str | Path) -> SimulationResult:
    """Read summary.json and timeseries.csv of a simulate output folder."""
    run_dir = Path(run_dir)
    summary_path, series_path = run_dir / "summary.json", run_dir / "timeseries.csv"
    try:
        summary = json.loads(summary_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(summary_path, "<file>", str(summary_path),
                         f"not a dlcc simulate folder (summary.json unreadable: {exc})") from None
    try:
        with open(series_path) as handle:
            header = handle.readline().strip().split(",")
        table = np.loadtxt(series_path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(series_path, "<file>", str(series_path),
                         f"not a dlcc timeseries (unreadable: {exc})") from None
    column = {name: i for i, name in enumerate(header)}

    def columns(*names: str) -> np.ndarray:
        missing = [n for n in names if n not in column]
        if missing:
            raise InputError(series_path, "line 1 (header)", missing[0],
                             "missing column: not a dlcc simulate timeseries")
        return table[:, [column[n] for n in names]]

    required = [f.name for f in fields(Metrics) if f.default is MISSING]
    metric_names = [f.name for f in fields(Metrics) if f.name in summary]  # older runs: fewer
    missing = [k for k in ("scenario", "robot", "payload_kg", "error_bound_m", "status",
                           *required) if k not in summary]
    if missing:
        raise InputError(summary_path, missing[0], None, "missing: not a dlcc simulate summary")
    if summary["status"] not in list(RunStatus):
        raise InputError(summary_path, "status", summary["status"],
                         f"must be one of {', '.join(RunStatus)}")
    dof = sum(1 for name in header if name.startswith("q") and name.endswith("_rad")
              and name[1:-4].isdigit())
    arrays = {key: columns(*(pattern.format(j + 1) for j in range(dof)))
              for key, pattern in _ARRAYS}
    metrics = Metrics(**{k: _number(summary[k]) for k in metric_names})
    return SimulationResult(
        scenario=summary["scenario"], robot=summary["robot"], payload_kg=summary["payload_kg"],
        error_bound_m=summary["error_bound_m"],
        goal_position=np.asarray(summary.get("goal_position_m",
                                             columns("x_d_m", "y_d_m", "z_d_m")[-1])),
        status=RunStatus(summary["status"]), message=summary.get("message", ""),
        t=columns("t_s")[:, 0], tool_position=columns("x_m", "y_m", "z_m"),
        tool_position_desired=columns("x_d_m", "y_d_m", "z_d_m"), metrics=metrics, **arrays)
