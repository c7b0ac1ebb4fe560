"""Study folders: study.json, points.csv (one row per point) and the study's figure.

points.csv has one row per point, the nominal scenario first (index -1).

While a study runs its folder is live: study.json records the spec (status "running"),
points.csv gains one complete line per finished point, written with a single append (a run
killed mid-write leaves at most a partial last line, which resuming drops), and the manifest
says the folder is incomplete; study.json also records the SHA-256 of every file the study
depends on (study_files: the study file, the scenario, the robot's TOML file or its URDF and
motors file), so resuming after any of them changed is refused. At the end (finished or Ctrl-C)
points.csv is rewritten in index order and study.json gets the summary, each atomically; a
finished study's manifest is then completed, and last the figure is drawn into the folder and
added to the manifest (a figure that fails is a warning, never a failed study:
io.output.draw_figures). Numbers are written with repr (exact round trip); empty cells are
None.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import shutil
from pathlib import Path

from dlcc.analysis.study import (
    COMPUTED,
    NOMINAL_INDEX,
    PointResult,
    StudyResult,
    measure_columns,
)
from dlcc.analysis.study_spec import StudySpec, study_files
from dlcc.errors import InputError
from dlcc.io.output import (
    MANIFEST,
    atomic_write,
    check_output_folder,
    draw_figures,
    staged_folder,
    write_json,
)
from dlcc.io.rundir import read_result_json
from dlcc.outcomes import PointStatus, StudyStatus
from dlcc.schema import MAX_CSV_BYTES, MAX_URDF_BYTES, read_bytes, read_text

STUDY_JSON, POINTS_CSV, FIGURE = "study.json", "points.csv", "study.png"
RUNNING = "running"  # study.json's status while the study runs (or was killed)
MAX_HASHED_BYTES = MAX_URDF_BYTES  # the largest input file a study reads
MAX_POINTS_BYTES = MAX_CSV_BYTES  # points.csv: 100,000 points of a few hundred bytes
MAX_FIELD_CHARS = 100_000  # a points.csv cell (a reason is a few hundred characters)
_FIXED = ("index", "status", "attempts", "varied")
_TEXT = {"limited_by"}
_INTEGER = {"binding_joint", "max_torque_ratio_joint"}


def header(spec: StudySpec, constraint_names) -> list[str]:
    """points.csv columns: index, status, draws, the varied side, the parameters' numbers,
    the measures and the reason a point failed."""
    return [*_FIXED, *spec.columns(), *measure_columns(spec.compute, constraint_names), "reason"]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def point_row(point: PointResult, spec: StudySpec, constraint_names) -> list[str]:
    """A point's points.csv row."""
    measures = [point.measures.get(c) for c in measure_columns(spec.compute, constraint_names)]
    return [_cell(v) for v in (point.index, point.status.value, point.attempts, point.varied,
                               *point.numbers, *measures, point.reason)]


def _parse(column: str, text: str):
    if text == "":
        return None
    if column in _TEXT:
        return text
    if text in ("true", "false"):
        return text == "true"
    if column in _INTEGER:
        return int(text)
    return float(text)


def point_from_row(row: dict[str, str], spec: StudySpec, constraint_names) -> PointResult:
    """A point back from its points.csv row (a dict by column)."""
    measures = {}
    status = PointStatus(row["status"])
    for column in measure_columns(spec.compute, constraint_names):
        if row[column] != "" or status in COMPUTED:
            measures[column] = _parse(column, row[column])
    if "limited_by" in measures and measures["limited_by"] is None:
        measures["limited_by"] = ""
    return PointResult(index=int(row["index"]), status=status,
                       numbers=tuple(float(row[c]) for c in spec.columns()), measures=measures,
                       attempts=int(row["attempts"]), varied=row["varied"], reason=row["reason"])


def _csv_line(cells: list[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def _read_points(path: Path, spec: StudySpec, constraint_names) -> dict[int, PointResult]:
    """The complete rows of a points.csv (a partial last line is dropped); a file that is not
    this study's table (not UTF-8, a field beyond MAX_FIELD_CHARS, an index outside the
    study, a value of the wrong kind) is an InputError naming its line."""
    text = read_text(path, MAX_POINTS_BYTES)
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    expected = header(spec, constraint_names)
    reader = csv.reader(io.StringIO(text))
    points: dict[int, PointResult] = {}
    previous = csv.field_size_limit(MAX_FIELD_CHARS)
    try:
        for number, cells in enumerate(reader, 1):
            if number == 1:
                if cells != expected:
                    raise InputError(path, "line 1 (header)", cells[:6], "not the columns of "
                                     "this study: was the study file changed?")
                continue
            if len(cells) != len(expected):
                raise InputError(path, f"line {number}", cells[:6], f"has {len(cells)} "
                                 f"fields; this study's rows have {len(expected)}")
            point = point_from_row(dict(zip(expected, cells, strict=True)), spec,
                                   constraint_names)
            if not NOMINAL_INDEX <= point.index < spec.point_count:
                raise InputError(path, f"line {number} (index)", point.index, f"must be "
                                 f"{NOMINAL_INDEX} to {spec.point_count - 1} in this study")
            points[point.index] = point
    except csv.Error as exc:
        raise InputError(path, f"line {reader.line_num}", str(exc)[:100], "not a dlcc points "
                         f"table (fields of at most {MAX_FIELD_CHARS} characters)") from None
    except (KeyError, ValueError, TypeError, OverflowError) as exc:
        raise InputError(path, f"line {reader.line_num}", str(exc)[:100],
                         "not a dlcc points table") from None
    finally:
        csv.field_size_limit(previous)
    return points


def _comparable(spec_dict: dict) -> dict:
    return {k: v for k, v in json.loads(json.dumps(spec_dict)).items() if k != "file"}


class StudyLog:
    """The live folder of a running study: finished points appended as they come."""

    def __init__(self, out: Path, spec: StudySpec, constraint_names, resume: bool):
        self.out, self.spec, self.names = Path(out), spec, tuple(constraint_names)
        self.finished: dict[int, PointResult] = {}
        check_output_folder(self.out, inputs=study_files(spec))
        points, summary = self.out / POINTS_CSV, self.out / STUDY_JSON
        if resume:
            if not points.is_file() or not summary.is_file():
                raise InputError("command line", "--resume", str(self.out),
                                 "holds no study to resume (no points.csv and study.json)")
            recorded = read_result_json(summary)
            spec_record = recorded.get("spec")
            if not isinstance(spec_record, dict) or \
                    _comparable(spec_record) != _comparable(spec.as_dict()):
                raise InputError(summary, "spec", spec_record.get("name") if isinstance(
                                     spec_record, dict) else spec_record,
                                 "the study file differs from the one this folder was "
                                 "started with; resume with that file, or start anew "
                                 "in another folder")
            hashes = recorded.get("inputs")
            hashes = hashes if isinstance(hashes, dict) else {}
            changed = [name for name, digest in _inputs(spec).items()
                       if hashes.get(name) != digest]
            if changed:
                raise InputError(summary, "inputs", changed[0], (
                    "this file changed since the study started" if changed[0] in hashes else
                    "this file's hash was not recorded when the study started (an older "
                    "dlcc, or another robot)") + ", so the finished points may not describe "
                    "it; start anew in another folder")
            self.finished = _read_points(points, spec, self.names)
            self._rewrite_points()  # drops a partial last line before appending again
        else:
            if summary.is_file() and read_result_json(summary).get("status") != \
                    StudyStatus.COMPLETE.value and points.is_file():
                raise InputError("command line", "--out", str(self.out),
                                 "holds an unfinished study; add --resume to continue it, or "
                                 "give another folder")
            if self.out.exists():
                shutil.rmtree(self.out)
            self.out.mkdir(parents=True)
            self._manifest(False)
            write_json(summary, _record(spec, self.names, RUNNING))
            self._rewrite_points()
        self._handle = open(points, "a", encoding="utf-8")  # noqa: SIM115 (held open)

    def _manifest(self, complete: bool) -> None:
        files = sorted(e.name for e in self.out.iterdir() if e.name != MANIFEST) \
            if complete else []
        write_json(self.out / MANIFEST, {"complete": complete, "kind": "study", "files": files})

    def _rewrite_points(self) -> None:
        _write_points(self.out / POINTS_CSV, self.spec, self.names,
                      [self.finished[i] for i in sorted(self.finished)])

    def append(self, point: PointResult) -> None:
        """Record a finished point: one complete line, flushed to the file at once."""
        self.finished[point.index] = point
        self._handle.write(_csv_line(point_row(point, self.spec, self.names)))
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self, result: StudyResult, plots: bool = True) -> None:
        """Points in index order, the summary and a complete manifest, then the figure
        (unless plots is False)."""
        self._handle.close()
        self._rewrite_points()
        write_json(self.out / STUDY_JSON, _record(self.spec, self.names, result.status, result))
        if result.status == StudyStatus.COMPLETE:
            self._manifest(True)
            if plots:
                draw_figures(self.out, study_figures(result))


def _write_points(path: Path, spec: StudySpec, constraint_names, points) -> None:
    """points.csv: the header and a row per point, in the order given (written atomically)."""
    text = "".join([_csv_line(header(spec, constraint_names)),
                    *(_csv_line(point_row(p, spec, constraint_names)) for p in points)])
    atomic_write(path, lambda temp: temp.write_text(text, encoding="utf-8"))


def _record(spec: StudySpec, constraint_names, status: str,
            result: StudyResult | None = None) -> dict:
    """study.json: the spec, the status, the input hashes and, once there is a result, the
    nominal outcome and the summary."""
    record = {"spec": spec.as_dict(), "status": str(status),
              "constraints": list(constraint_names), "inputs": _inputs(spec)}
    if result is not None:
        record["nominal"] = None if result.nominal is None else _point_dict(result.nominal)
        record["summary"] = result.summary()
    return record


def _inputs(spec: StudySpec) -> dict[str, str]:
    """SHA-256 of every file a study depends on (study_files: the study file, its scenario,
    the robot's TOML file or its URDF and motors file)."""
    return {str(path): hashlib.sha256(read_bytes(path, MAX_HASHED_BYTES)).hexdigest()
            for path in study_files(spec)}


def _point_dict(point: PointResult) -> dict:
    return {"index": point.index, "status": point.status.value, "numbers": list(point.numbers),
            "measures": dict(point.measures), "attempts": point.attempts,
            "varied": point.varied, "reason": point.reason}


def study_figures(result: StudyResult):
    """study.png (none for a grid of 3+ parameters), drawn by dlcc.plots.study_figure."""
    def make():
        from dlcc import plots

        return plots.study_figure(result)
    return [(FIGURE, make)]


def write_study(result: StudyResult, out: Path, plots: bool = True) -> list[Path]:
    """study.json and points.csv of a study result into folder out (as a unit), then study.png
    (unless plots is False)."""
    names = result.constraint_names
    with staged_folder(out) as stage:
        nominal = [] if result.nominal is None else [result.nominal]
        _write_points(stage / POINTS_CSV, result.spec, names, nominal + list(result.points))
        write_json(stage / STUDY_JSON, _record(result.spec, names, result.status, result))
        written = sorted(e.name for e in stage.iterdir())
    drawn = draw_figures(out, study_figures(result)) if plots and result.points else []
    return [Path(out) / name for name in written] + drawn


def read_study(folder: Path) -> StudyResult:
    """A study folder back into a StudyResult."""
    record = read_result_json(folder / STUDY_JSON)
    try:
        spec = StudySpec.from_dict(record["spec"])
        names = tuple(record["constraints"])
        status = StudyStatus(record["status"]) if record["status"] != RUNNING \
            else StudyStatus.INTERRUPTED
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(folder / STUDY_JSON, "<record>", str(exc)[:100],
                         "not a dlcc study record") from None
    points = _read_points(folder / POINTS_CSV, spec, names)
    nominal = points.pop(NOMINAL_INDEX, None)
    return StudyResult(spec=spec, status=status, nominal=nominal,
                       points=tuple(points[i] for i in sorted(points)), constraint_names=names)
