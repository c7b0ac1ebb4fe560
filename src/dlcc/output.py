"""Result files written atomically: a temporary file in the target folder, then os.replace.

An interrupted run therefore leaves either the previous file or the complete new one, never a
half-written file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call write(temp_path) then move the temporary file onto path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    try:
        write(Path(temp))
        os.replace(temp, path)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise
    return path


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: Path, data: dict) -> Path:
    """JSON file (non-finite floats as null / "inf")."""
    text = json.dumps(_jsonable(data), indent=2) + "\n"
    return atomic_write(path, lambda temp: temp.write_text(text))


def write_csv(path: Path, header: Sequence[str], columns: np.ndarray) -> Path:
    """CSV of a (rows, len(header)) float array with a header line."""
    return atomic_write(path, lambda temp: np.savetxt(
        temp, columns, delimiter=",", header=",".join(header), comments="", fmt="%.10g"))


def save_figure(path: Path, figure) -> Path:
    """A matplotlib figure as PNG (the caller owns and closes the figure)."""
    return atomic_write(path, lambda temp: figure.savefig(temp, format="png", dpi=110))


def timeseries_table(result) -> tuple[list[str], np.ndarray]:
    """Header (names with units) and columns of a simulation result's time series."""
    dof = result.q.shape[1]
    groups = [("q{}_rad", result.q), ("qd{}_rad_s", result.qd), ("q_d{}_rad", result.q_d),
              ("qd_d{}_rad_s", result.qd_d), ("tau_cmd{}_nm", result.tau_command),
              ("tau_applied{}_nm", result.tau_applied), ("tau_min{}_nm", result.tau_min),
              ("tau_max{}_nm", result.tau_max)]
    header = ["t_s"]
    columns = [result.t[:, None]]
    for pattern, values in groups:
        header += [pattern.format(j + 1) for j in range(dof)]
        columns.append(values)
    header += ["x_m", "y_m", "z_m", "x_d_m", "y_d_m", "z_d_m", "error_m"]
    error = np.linalg.norm(result.tool_position_desired - result.tool_position, axis=1)
    columns += [result.tool_position, result.tool_position_desired, error[:, None]]
    return header, np.hstack(columns)


def write_simulation(result, out: Path) -> list[Path]:
    """summary.json, timeseries.csv and the four figures of a simulation into folder out."""
    from dlcc import plots

    out = Path(out)
    written = [write_json(out / "summary.json", result.summary()),
               write_csv(out / "timeseries.csv", *timeseries_table(result))]
    for name, make in (("joint_angles.png", plots.joint_angles),
                       ("joint_torques.png", plots.joint_torques),
                       ("path_3d.png", plots.path_3d),
                       ("tracking_error.png", plots.tracking_error)):
        written.append(_figure(out / name, make, result))
    return written


def _figure(path: Path, make, result) -> Path:
    from dlcc import plots

    figure = make(result)
    try:
        return save_figure(path, figure)
    finally:
        plots.close(figure)


def write_capacity(result, out: Path) -> list[Path]:
    """capacity.json and capacity.png of a DLCC search into folder out."""
    from dlcc import plots

    out = Path(out)
    written = [write_json(out / "capacity.json", result.as_dict())]
    if result.evaluations:
        written.append(_figure(out / "capacity.png", plots.capacity_curve, result))
    return written


TRADEOFF_COLUMNS = ("natural_frequency", "damping_ratio", "kp", "kd", "max_error_m",
                    "max_torque_ratio", "saturated", "dlcc_kg", "pareto")


def write_tradeoff(result, out: Path) -> list[Path]:
    """tradeoff.json, tradeoff.csv and tradeoff.png (Pareto figure) into folder out."""
    from dlcc import plots

    out = Path(out)
    rows = np.array([[np.nan if getattr(p, c) is None else float(getattr(p, c))
                      for c in TRADEOFF_COLUMNS] for p in result.points]).reshape(
                          -1, len(TRADEOFF_COLUMNS))
    header = ["natural_frequency_rad_s", "damping_ratio", "kp_1_s2", "kd_1_s", "max_error_m",
              "max_torque_ratio", "saturated", "dlcc_kg", "pareto"]
    written = [write_json(out / "tradeoff.json", result.as_dict()),
               write_csv(out / "tradeoff.csv", header, rows)]
    if result.points:
        written.append(_figure(out / "tradeoff.png", plots.pareto, result))
    return written


def write_comparison(comparison, out: Path) -> list[Path]:
    """compare.json and the two comparison figures into folder out."""
    from dlcc import plots

    out = Path(out)
    return [write_json(out / "compare.json", comparison.summary),
            _figure(out / "compare_joint_angles.png", plots.compare_joint_angles, comparison),
            _figure(out / "compare_path_3d.png", plots.compare_path, comparison)]


def write_joint_log(path: Path, t: np.ndarray, q: np.ndarray) -> Path:
    """A joint-angle CSV in the measured-data format (t_s, q1_rad ... q6_rad)."""
    header = ["t_s"] + [f"q{j + 1}_rad" for j in range(q.shape[1])]
    return write_csv(path, header, np.column_stack([t, q]))
