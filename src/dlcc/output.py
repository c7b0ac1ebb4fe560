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
        figure = make(result)
        written.append(save_figure(out / name, figure))
        plots.close(figure)
    return written
