"""Result folders read back: a `dlcc simulate` folder into a SimulationResult, a comparison
folder into a Comparison, and the JSON records of the other results (their `load` methods).

A simulate folder holds summary.json (headline numbers and metrics) and timeseries.csv (the
arrays, column names with units, 17 significant digits, as written by dlcc.io.output).
"""

from __future__ import annotations

import json
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np

from dlcc.errors import InputError
from dlcc.io.output import LAW_STATE_PREFIX
from dlcc.outcomes import RunStatus
from dlcc.schema import MAX_JSON_BYTES, read_text
from dlcc.simulation.metrics import Metrics
from dlcc.simulation.runner import SimulationResult

_ARRAYS = (("q", "q{}_rad"), ("qd", "qd{}_rad_s"), ("q_d", "q_d{}_rad"), ("qd_d", "qd_d{}_rad_s"),
           ("tau_command", "tau_cmd{}_nm"), ("tau_applied", "tau_applied{}_nm"),
           ("tau_min", "tau_min{}_nm"), ("tau_max", "tau_max{}_nm"))


def _number(value):
    """JSON numbers as written by dlcc.io.output ("inf"/"-inf" strings); null stays None (a
    field not computed; dlcc.io.output also writes NaN as null, which metrics never hold)."""
    if isinstance(value, str) and value in ("inf", "-inf"):
        return float(value)
    if isinstance(value, list):
        return [_number(v) for v in value]
    return value


def read_result_json(path: Path) -> dict:
    """A result's JSON record; InputError naming the file if it is missing or malformed."""
    try:
        data = json.loads(read_text(path, MAX_JSON_BYTES))
    except (ValueError, RecursionError) as exc:  # ValueError: also an int of 5000 digits
        raise InputError(path, "<file>", str(path), f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(path, "<root>", type(data).__name__, "must be a JSON object")
    return data


def load_comparison(folder: str | Path):
    """compare.json and compare.csv of a comparison folder back into a Comparison."""
    from dlcc.analysis.compare import Comparison

    folder = Path(folder)
    summary = read_result_json(folder / "compare.json")
    table, header = _read_table(folder / "compare.csv")
    dof = sum(1 for name in header if name.startswith("q_sim"))
    column = {name: i for i, name in enumerate(header)}

    def pick(*names: str) -> np.ndarray:
        return table[:, [column[n] for n in names]]

    return Comparison(
        t=table[:, 0], q_simulated=pick(*(f"q_sim{j + 1}_rad" for j in range(dof))),
        q_measured=pick(*(f"q_meas{j + 1}_rad" for j in range(dof))),
        tool_simulated=pick("x_sim_m", "y_sim_m", "z_sim_m"),
        tool_measured=pick("x_meas_m", "y_meas_m", "z_meas_m"), summary=summary)


def _read_table(path: Path) -> tuple[np.ndarray, list[str]]:
    try:
        with open(path) as handle:
            header = handle.readline().strip().split(",")
        return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2), header
    except (OSError, ValueError) as exc:
        raise InputError(path, "<file>", str(path), f"not a dlcc table ({exc})") from None


def robot_overrides_of(summary_path: Path, summary: dict) -> dict:
    """The robot-file overrides a run summary records (none in older runs)."""
    overrides = summary.get("robot_overrides", {})  # older runs: none
    if not isinstance(overrides, dict):
        raise InputError(summary_path, "robot_overrides", overrides,
                         "must map dotted robot-file paths to values")
    return overrides


def load_run(run_dir: str | Path) -> SimulationResult:
    """Read summary.json and timeseries.csv of a simulate output folder."""
    run_dir = Path(run_dir)
    summary_path, series_path = run_dir / "summary.json", run_dir / "timeseries.csv"
    summary = read_result_json(summary_path)
    table, header = _read_table(series_path)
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
    state_names = tuple(summary.get("law_state_names", ()))  # older runs: FL, no state
    if not all(isinstance(name, str) for name in state_names):
        raise InputError(summary_path, "law_state_names", summary["law_state_names"],
                         "must be a list of column names")
    law_state = (columns(*(LAW_STATE_PREFIX + name for name in state_names)) if state_names
                 else np.zeros((len(table), 0)))
    return SimulationResult(
        law=str(summary.get("law", "fl")), law_state=law_state, law_state_names=state_names,
        scenario=summary["scenario"], robot=summary["robot"], payload_kg=summary["payload_kg"],
        robot_overrides=robot_overrides_of(summary_path, summary),
        error_bound_m=summary["error_bound_m"],
        goal_position=np.asarray(summary.get("goal_position_m",
                                             columns("x_d_m", "y_d_m", "z_d_m")[-1])),
        status=RunStatus(summary["status"]), message=summary.get("message", ""),
        t=columns("t_s")[:, 0], tool_position=columns("x_m", "y_m", "z_m"),
        tool_position_desired=columns("x_d_m", "y_d_m", "z_d_m"), metrics=metrics, **arrays)


OPTIMAL_SAMPLES = ("q", "qd", "qdd", "u", "u_min", "u_max")  # optimal.csv's column groups


def load_optimal(folder: str | Path):
    """optimal.json and optimal.csv (the finest solve's dense samples) back into an
    OptimalResult."""
    from dataclasses import replace

    from dlcc.analysis.optimal import OptimalResult
    from dlcc.io.output import optimal_table

    folder = Path(folder)
    result = OptimalResult.from_dict(read_result_json(folder / "optimal.json"))
    best = result.best
    if not best.solved:
        return result
    table, header = _read_table(folder / "optimal.csv")
    expected, _ = optimal_table(best)
    if header != expected:
        raise InputError(folder / "optimal.csv", "line 1 (header)", ",".join(header),
                         f"must be {','.join(expected)} (as dlcc optimal-capacity writes it)")
    dof = best.q_nodes.shape[1]
    groups = {name: table[:, 1 + i * dof:1 + (i + 1) * dof]
              for i, name in enumerate(OPTIMAL_SAMPLES)}
    return replace(result, solutions=(*result.solutions[:-1],
                                      replace(best, t=table[:, 0], **groups)))
