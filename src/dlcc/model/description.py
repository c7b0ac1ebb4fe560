"""Robot descriptions by name or path: resolve a robot, read its record, validate it.

A robot is a TOML file of DH rows (dlcc.model.dh), a URDF file with a motors file beside it,
or an arm of the example-robot-data package by name ("example-robot-data:ur5",
dlcc.model.catalog), both URDF kinds loaded by dlcc.model.urdf, or a *URDF robot file*: a
TOML file whose top-level `urdf` names one of those URDF arms (a catalog name, or a .urdf path
relative to the file) and whose other keys are the arm's choices and set values, as a
scenario's `robot = { name = ..., ... }` table gives them (`dlcc identify` writes one).
Every kind has a *record*: the dict its file parses from (TOML) or the same layout extracted
from the URDF's model (links[i].mass, .com, .inertia, .armature, .q_min, .q_max, .qd_max,
motors.stall_torque, motors.no_load_speed, gravity, tool); parameter overrides set dotted
paths of that record before it is validated, so every parameter of any arm is set the same
way.

Descriptions are immutable: a payload gives a new description (never mutate a robot).
"""

from __future__ import annotations

import difflib
import pickle
import re
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dlcc.errors import InputError
from dlcc.model import catalog
from dlcc.model.checks import (  # noqa: F401 (re-exported: the names other modules import)
    MOTOR_FORMS,
    breaks_triangle_inequality,
    check_inertia,
    check_joint_count,
    motor_sources,
    restate_armature,
    rpy_to_matrix,
)
from dlcc.model.dh import parse_description
from dlcc.model.payload import make_payload, with_payload  # noqa: F401 (re-exported)
from dlcc.model.types import (  # noqa: F401 (re-exported)
    MAX_INERTIA,
    MAX_JOINTS,
    MIN_MOTOR_VALUE,
    Body,
    Link,
    Motors,
    Payload,
    RobotDescription,
    ToolBody,
)
from dlcc.model.urdf import (  # noqa: F401 (re-exported)
    URDF_JOINT_TYPES,
    URDF_LIMITS,
    UrdfArm,
    build_urdf_model,
    is_choice,
    motors_template,
    parse_urdf_record,
    tip_frame_id,
    urdf_record,
)
from dlcc.schema import Table, apply_overrides, bundled_index, path_exists, read_toml, split_path
from dlcc.schema.files import (
    MAX_TOML_BYTES,
    MAX_URDF_BYTES,
    file_digest,
    parse_toml,
    read_text,
)

ROBOT_SUFFIX = ".toml"
# a scenario's [robot] table: the arm's name, a URDF arm's choices (tip, locked_joints, motors
# as a file) and every parameter `--set robot....` sets (links, motors, tool, gravity)
ROBOT_TABLE_KEYS = ("name", "tip", "locked_joints", "motors", "links", "tool", "gravity")
URDF_CHOICES = ("tip", "locked_joints")  # and motors given as a file name
URDF_FILE_KEY = "urdf"  # a TOML robot file with this top-level key is a URDF robot file
# a URDF robot file's keys: the URDF, the arm's own name, description and source, then what a
# scenario's [robot] table sets
URDF_FILE_KEYS = (URDF_FILE_KEY, "name", "description", "source", *ROBOT_TABLE_KEYS[1:])


def _bundled_robot_paths() -> dict[str, Path]:
    """The robot files bundled with dlcc by name (motors files left out), from the package
    folder's one listing per process (schema.bundled_index)."""
    return {name: path for name, path in bundled_index("dlcc.robots").items()
            if not name.endswith(".motors")}


def bundled_robot_names() -> list[str]:
    """Names of the robots bundled with dlcc (TOML files; catalog arms not included)."""
    return sorted(_bundled_robot_paths())


def bundled_robots() -> dict[str, str]:
    """Names of the robots dlcc loads by name (bundled files, then the example-robot-data
    arms), with their one-line descriptions."""
    names = {name: str(read_toml(path).get("description", ""))
             for name, path in sorted(_bundled_robot_paths().items())}
    for name, arm in catalog.catalog().items():
        names[name] = f"{arm.description} [URDF of {catalog.PACKAGE}]"
    return names


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """Path of a bundled robot by name, of an example-robot-data arm's URDF, or of a robot
    file given by path."""
    if catalog.is_catalog_name(name_or_path):
        return catalog.catalog_urdf(catalog.catalog_arm(str(name_or_path)))
    candidate = Path(name_or_path)
    if str(name_or_path) == "":
        raise InputError("robot", "name", "", "must name a bundled robot or a .toml/.urdf file")
    if candidate.suffix in (".toml", ".urdf") or path_exists(candidate):
        return candidate  # read_toml / read_text say what is wrong with it, if anything
    bundled = _bundled_robot_paths()
    if str(name_or_path) not in bundled:
        known = ", ".join(bundled_robot_names() + list(catalog.catalog()))
        raise InputError("robot", "name", str(name_or_path), f"not a bundled robot ({known}) "
                         "nor an existing .toml/.urdf file")
    return bundled[str(name_or_path)]


def robot_files(name_or_path: str | Path,
                overrides: Mapping[str, Any] | None = None) -> tuple[Path, ...]:
    """The files a robot is read from: its TOML file, or a URDF and its motors file (dlcc
    reads no meshes: a URDF's geometry is not loaded); a URDF robot file, then its URDF's."""
    path = resolve_robot_path(name_or_path)
    urdf_file = _urdf_robot_file(name_or_path)
    if urdf_file is not None:
        _, values, target = urdf_file
        return (path, *robot_files(target, {**values, **(overrides or {})}))
    if path.suffix != ".urdf":
        return (path,)
    motors = (overrides or {}).get("motors")
    if isinstance(motors, str):
        return (path,) if motors == URDF_LIMITS else (path, Path(motors))
    if catalog.is_catalog_name(name_or_path):
        return (path,)
    return path, path.with_name(path.stem + ".motors.toml")


def _urdf_target(path: Path, value: Any) -> str:
    """What a URDF robot file's `urdf` value names: a catalog name, or the .urdf path
    (relative to the file's folder); InputError unless it is one of those."""
    if not isinstance(value, str) or not (catalog.is_catalog_name(value)
                                          or value.endswith(".urdf")):
        raise InputError(path, URDF_FILE_KEY, value, f"must name a URDF arm: "
                         f"{catalog.PREFIX}NAME or a .urdf file (relative to this file)")
    if catalog.is_catalog_name(value):
        try:
            catalog.catalog_arm(value)
        except InputError as exc:
            raise InputError(path, URDF_FILE_KEY, value, exc.rule) from None
        return value
    return str(path.parent / value)


def _urdf_file_data(name_or_path: str | Path) -> dict | None:
    """A URDF robot file's table (a .toml with a top-level `urdf`); None for another robot."""
    if is_urdf_robot(name_or_path, files=False):
        return None
    path = resolve_robot_path(name_or_path)
    if path.suffix != ROBOT_SUFFIX or not path_exists(path):
        return None
    text = read_text(path, MAX_TOML_BYTES)
    if not _URDF_KEY_LINE.search(text):  # no line can set it: not parsed (a DH robot, cheaply)
        return None
    data = parse_toml(text, path)
    return data if URDF_FILE_KEY in data else None


_URDF_KEY_LINE = re.compile(rf"^[ \t]*[\"']?{URDF_FILE_KEY}[\"']?[ \t]*=", re.M)


def _urdf_robot_file(name_or_path: str | Path
                     ) -> tuple[UrdfArm, dict[str, Any], str] | None:
    """A URDF robot file's arm (its URDF, with the file's name, description and source), the
    values it sets (as robot overrides, a scenario's [robot] table's) and what its `urdf`
    names (`_urdf_target`); None for any other robot."""
    data = _urdf_file_data(name_or_path)
    if data is None:
        return None
    path = resolve_robot_path(name_or_path)
    target = _urdf_target(path, data[URDF_FILE_KEY])
    own = Table({k: data[k] for k in (URDF_FILE_KEY, "name", "description", "source")
                 if k in data}, path)
    own.string(URDF_FILE_KEY)  # checked by _urdf_target
    base = _urdf_arm(target)
    arm = UrdfArm(name=own.string("name", path.stem), urdf=base.urdf,
                  description=own.string("description", base.description),
                  source=own.string("source", base.source), tip=base.tip, motors=base.motors)
    own.finish()
    values = {k: v for k, v in data.items() if k not in (URDF_FILE_KEY, "name", "description",
                                                          "source")}
    return arm, _table_overrides(values, path, URDF_FILE_KEYS, "", rows=True), target


def _urdf_arm(name_or_path: str | Path) -> UrdfArm:
    urdf_file = _urdf_robot_file(name_or_path)
    if urdf_file is not None:
        return urdf_file[0]
    if catalog.is_catalog_name(name_or_path):
        arm = catalog.catalog_arm(str(name_or_path))
        path = catalog.catalog_urdf(arm)
        return UrdfArm(name=arm.name, urdf=path, description=arm.description,
                       source=f"{catalog.PACKAGE} {catalog.data_version()}: {arm.urdf}",
                       tip=arm.tip, motors=arm.motors)
    path = resolve_robot_path(name_or_path)
    return UrdfArm(name=path.stem, urdf=path, source=str(path))


def is_urdf_robot(name_or_path: str | Path, files: bool = True) -> bool:
    """Whether a robot name or path is a URDF arm (a .urdf file or a catalog name, and with
    `files` a URDF robot file: a .toml whose top-level `urdf` names one)."""
    if catalog.is_catalog_name(name_or_path) or Path(name_or_path).suffix == ".urdf":
        return True
    if not files:
        return False
    try:
        return _urdf_file_data(name_or_path) is not None
    except InputError:  # not readable: its load says why
        return False


def _file_values(name_or_path: str | Path, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The overrides with a URDF robot file's own values under them (the caller's win)."""
    urdf_file = _urdf_robot_file(name_or_path)
    return dict(overrides) if urdf_file is None else {**urdf_file[1], **overrides}


def urdf_file_values(name_or_path: str | Path) -> dict[str, Any]:
    """The values a URDF robot file sets (as robot overrides); {} for any other robot."""
    urdf_file = _urdf_robot_file(name_or_path)
    return {} if urdf_file is None else dict(urdf_file[1])


def urdf_source(name_or_path: str | Path) -> tuple[str, str]:
    """What a URDF arm is built from: its URDF (a catalog name, or the .urdf file's absolute
    path) and its motors choice (a motors file's absolute path, or "urdf-limits")."""
    path = resolve_robot_path(name_or_path)
    if catalog.is_catalog_name(name_or_path):
        target = str(name_or_path)
    else:
        urdf_file = _urdf_robot_file(name_or_path)
        target = str(path) if urdf_file is None else urdf_file[2]
        target = target if catalog.is_catalog_name(target) else str(Path(target).resolve())
    files = robot_files(name_or_path)
    index = next(i for i, file in enumerate(files) if file.suffix == ".urdf")
    motors = str(files[index + 1].resolve()) if len(files) > index + 1 else URDF_LIMITS
    return target, motors


def robot_reference(description: RobotDescription) -> str:
    """What loads this robot again: its catalog name for a catalog arm, else its file."""
    if catalog.is_catalog_name(description.name) and description.file == _label(
            description.name):
        return description.name
    return description.file


def robot_record(name_or_path: str | Path,
                 overrides: Mapping[str, Any] | None = None) -> dict:
    """The robot's record (the table its parameters are set in by dotted path) with the
    overrides applied: its TOML table, or a URDF arm's extracted record."""
    overrides = dict(overrides or {})
    if is_urdf_robot(name_or_path):
        overrides = _file_values(name_or_path, overrides)
        record, _ = urdf_record(_urdf_arm(name_or_path), overrides)
        values = {k: v for k, v in overrides.items() if not is_choice(k, v)}
        return apply_overrides(_other_forms_replaced(record, values), values,
                               _label(name_or_path))
    path = resolve_robot_path(name_or_path)
    return apply_overrides(_other_forms_replaced(read_toml(path), overrides), overrides, path)


def _other_forms_replaced(record: dict, overrides: Mapping[str, Any]) -> dict:
    """The record without the motor values an override gives in another form: setting
    motors.stall_torque where the file gives motor_stall_torque (or back) replaces it (and an
    efficiency with it), so `--set robot.motors.stall_torque=[...]` works on either form; one
    file, or one set of overrides, giving both forms is still refused."""
    motors = record.get("motors")
    if not isinstance(motors, dict):
        return record
    named = {path[len("motors."):] for path in overrides if path.startswith("motors.")}
    kept = dict(motors)
    for joint, motor_side in MOTOR_FORMS:
        forms = (joint, *motor_side)
        if any(form in named for form in forms):
            for form in forms:
                if form not in named:
                    kept.pop(form, None)
            if joint in named and "efficiency" not in named and joint == "stall_torque":
                kept.pop("efficiency", None)
    return record if kept == motors else {**record, "motors": kept}


def _label(name_or_path: str | Path) -> str:
    return (f"robot {name_or_path}" if catalog.is_catalog_name(name_or_path)
            else str(resolve_robot_path(name_or_path)))  # a URDF robot file: its own path


def load_description(name_or_path: str | Path,
                     overrides: Mapping[str, Any] | None = None) -> RobotDescription:
    """Load and validate a robot by bundled name, example-robot-data name or path (.toml DH
    file or .urdf); overrides set dotted paths of its record before validation
    ({"links[4].armature": 0.1}; for a URDF arm also "tip", "locked_joints", "motors").

    Parsed once per name, overrides and content: a later call whose files hold the same
    bytes (SHA-256) returns the same (immutable) description and repeats its warnings; an
    edited file is parsed again."""
    overrides = dict(overrides or {})
    key = _cache_key(name_or_path, overrides)
    if key is None:  # a file that cannot be read, or overrides that cannot be keyed
        return _load_description(name_or_path, overrides)
    return _PARSED.get(key, lambda: _load_description(name_or_path, overrides),
                       still=lambda: _cache_key(name_or_path, overrides) == key)


class WarningCache:
    """A small cache (least recently used out) of computed values with the warnings each
    computation gave: a hit returns the same value and says its warnings again, as the
    computation would. Thread-safe; one computation at a time (catch_warnings swaps the
    process's warning filters)."""

    def __init__(self, size: int):
        self.size = size
        self._entries: OrderedDict[Any, tuple[Any, tuple]] = OrderedDict()
        self._lock = threading.Lock()
        self._computing = threading.Lock()

    def get(self, key: Any, compute: Callable[[], Any],
            still: Callable[[], bool] = lambda: True) -> Any:
        """The value remembered for key, else compute()'s (remembered where still() holds
        after it: the inputs did not change while it ran); its warnings said again (stack
        level 3: the caller of the function that calls get)."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
        if entry is None:
            with self._computing, warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                value = compute()
            entry = (value, tuple(caught))
            if still():
                with self._lock:
                    self._entries[key] = entry
                    while len(self._entries) > self.size:
                        self._entries.popitem(last=False)
        value, caught = entry
        for message in caught:
            warnings.warn(message.message, stacklevel=3)
        return value

    def clear(self) -> None:
        """Forget every value."""
        with self._lock:
            self._entries.clear()


PARSED_CACHE_SIZE = 32  # robot descriptions kept parsed (name, overrides, content)
_PARSED = WarningCache(PARSED_CACHE_SIZE)


def _cache_key(name_or_path: str | Path, overrides: dict[str, Any]) -> tuple | None:
    """What names a parse: the robot as given, its overrides (pickled), and the path and
    SHA-256 of every file it is read from (None for one that does not exist); None where a
    file cannot be read (the parse itself then says why) or the overrides cannot be
    pickled."""
    try:
        files = robot_files(name_or_path, overrides)
        contents = tuple((str(path), file_digest(path, MAX_URDF_BYTES)) for path in files)
        settings = pickle.dumps(sorted(overrides.items()), protocol=5)
    except (InputError, OSError, TypeError, ValueError, pickle.PicklingError):
        return None
    return (type(name_or_path).__name__, str(name_or_path), settings, contents)


def _load_description(name_or_path: str | Path, overrides: dict[str, Any]) -> RobotDescription:
    """load_description without its cache."""
    if is_urdf_robot(name_or_path):
        overrides = _file_values(name_or_path, overrides)
        record, built = urdf_record(_urdf_arm(name_or_path), overrides)
        values = {k: v for k, v in overrides.items() if not is_choice(k, v)}
        label = _label(name_or_path)
        return parse_urdf_record(apply_overrides(_other_forms_replaced(record, values), values,
                                                 label), built, label)
    path = resolve_robot_path(name_or_path)
    chosen = [k for k, v in overrides.items() if is_choice(k, v) and k != "motors"]
    if chosen:
        key = chosen[0]
        raise InputError(path, key, overrides[key], "tip and locked_joints choose a URDF arm's "
                         "tool frame and locked joints; this is a DH robot file")
    return parse_description(apply_overrides(_other_forms_replaced(read_toml(path), overrides),
                                             overrides, path), path)


def robot_entry(value: Any, source: str | Path) -> tuple[str, dict[str, Any]]:
    """A scenario's `robot`: a name or path, or a table {name = ..., tip = ..., locked_joints
    = {...}, motors = ..., tool = {...}, ...} whose other keys set the robot as `--set
    robot....` does (a URDF arm's choices, and parameters: nested tables become dotted paths,
    `tool = { mass = 1.2 }` is tool.mass; a quoted key may be a path, "links[5].mass");
    returns (name, those as robot overrides). A relative motors path is taken from the
    scenario's folder."""
    if isinstance(value, str):
        return value, {}
    if not isinstance(value, dict):
        raise InputError(source, "robot", value, "must name a robot, or be a table "
                         f"({', '.join(ROBOT_TABLE_KEYS)})")
    name = value.get("name")
    overrides = _table_overrides({k: v for k, v in value.items() if k != "name"}, source,
                                 ROBOT_TABLE_KEYS, "robot.")
    if not isinstance(name, str) or not name:
        raise InputError(source, "robot.name", name, "must name a bundled robot, an "
                         f"{catalog.PREFIX}NAME arm or a .urdf file")
    choices = [key for key in overrides if key in URDF_CHOICES
               or key == "motors" and isinstance(overrides[key], str)]
    if choices and not is_urdf_robot(name):
        raise InputError(source, f"robot.{choices[0]}", overrides[choices[0]],
                         "tip, locked_joints and motors (a file) are choices for a URDF arm; "
                         f"{name} is not one")
    return name, overrides


def _table_overrides(value: dict, source: str | Path, allowed: Sequence[str], prefix: str,
                     rows: bool = False) -> dict[str, Any]:
    """A table of a robot's choices and values (a scenario's [robot] table, a URDF robot
    file) as robot overrides: each key checked against `allowed` (named in errors with
    `prefix`), nested tables flattened to dotted paths (with `rows`, an array of tables too:
    links[i].mass), a relative motors file taken from the source's folder."""
    for key in value:
        head = split_path(key, source)[0]
        if head not in allowed:
            close = difflib.get_close_matches(str(head), allowed, n=1)
            raise InputError(source, f"{prefix}{key}", value[key],
                             f"unknown key (allowed here: {', '.join(allowed)})"
                             + (f"; did you mean {close[0]}?" if close else ""))
    overrides: dict[str, Any] = {}
    for key, item in value.items():
        overrides.update(_dotted(key, item, rows))
    motors = overrides.get("motors")
    if "motors" in overrides and (not isinstance(motors, str) or not motors.strip()):
        raise InputError(source, f"{prefix}motors", motors, "must name a motors file (.toml, "
                         f"relative to the {'scenario' if prefix else 'file'}'s folder) or be "
                         f"{URDF_LIMITS!r}")
    if isinstance(motors, str) and motors != URDF_LIMITS:
        local = Path(source).parent / motors
        if not Path(motors).is_absolute() and path_exists(local):
            overrides["motors"] = str(local.resolve())
        elif not path_exists(motors):
            raise InputError(source, f"{prefix}motors", motors, "names no file (a motors "
                             f".toml, relative to the {'scenario' if prefix else 'file'}'s "
                             f"folder) and is not {URDF_LIMITS!r}")
    return overrides


def _dotted(path: str, value: Any, rows: bool = False) -> dict[str, Any]:
    """A [robot] table entry as dotted override paths (nested tables flattened, with `rows`
    an array of tables too, row by row; a URDF arm's locked_joints table is one value)."""
    if (rows and isinstance(value, list) and value
            and all(isinstance(row, dict) for row in value)):
        flat: dict[str, Any] = {}
        for index, row in enumerate(value):
            flat.update(_dotted(f"{path}[{index}]", row, rows))
        return flat
    if not isinstance(value, dict) or path == "locked_joints" or not value:
        return {path: value}
    flat = {}
    for key, inner in value.items():
        flat.update(_dotted(f"{path}.{key}", inner, rows))
    return flat


def robot_motor_sources(name_or_path: str | Path,
                        overrides: Mapping[str, Any] | None = None) -> tuple[str, ...]:
    """Where this robot's joint-side drive values came from (given, the datasheet's
    conversion, a URDF limit), one line per quantity (dlcc.model.checks.motor_sources)."""
    description = load_description(name_or_path, overrides)
    return motor_sources(description.motors, description.armature)


def robot_assumptions(name_or_path: str | Path,
                      overrides: Mapping[str, Any] | None = None,
                      varied: Sequence[str] = ()) -> tuple[str, ...]:
    """What dlcc assumed rather than read for this robot (RobotDescription.assumptions), less
    what the scenario paths `varied` set (a study varying robot.links[i].armature assumes no
    rotor inertia on the joints it varies, only on those it leaves alone)."""
    description = load_description(name_or_path, overrides)
    joints = {int(match.group(1)) + 1 for path in varied
              if (match := _ARMATURE_PATH.fullmatch(path))}
    if not joints:
        return description.assumptions
    return restate_armature(description.assumptions, description.armature, joints)


_ARMATURE_PATH = re.compile(r"robot\.links\[(\d+)\]\.armature")
