"""Robot descriptions: load and validate robot data files, attach payloads.

A robot is described by standard Denavit-Hartenberg rows (Craig's "distal" convention as used
by Corke: frame i-1 -> i is Rz(theta_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)), per-link
inertial parameters expressed in the DH link frame i (mass in kg, centre of mass in m, inertia
about the centre of mass in kg m^2), a tool frame relative to the last link frame, gravity
(m/s^2) and the motor table of Eqs. 22-23 (stall torque Us in N m, no-load speed ws in rad/s).
A robot may instead come from a URDF file, with its motor table in a TOML file beside it.

Descriptions are immutable: a payload gives a new description (never mutate a robot).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.errors import InputError
from dlcc.records import value_type
from dlcc.schema import (
    MAX_URDF_BYTES,
    Table,
    apply_overrides,
    check_array,
    check_number,
    parse_decimal,
    path_exists,
    read_text,
    read_toml,
)

ROBOT_SUFFIX = ".toml"
MAX_JOINTS = 16  # dlcc's algorithms are dense in the joint count; 6R arms are the target
MIN_MOTOR_VALUE = 1e-9  # N m, rad/s: smaller stall torques or speeds overflow the torque use
MAX_INERTIA = 1e12  # kg m^2: far above any arm, far below float overflow in the dynamics
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


@dataclass(frozen=True)
@value_type
class Link:
    """One DH row with the inertial parameters of the link it moves (SI units, radians)."""

    a: float
    alpha: float
    d: float
    theta_offset: float
    mass: float
    com: np.ndarray  # (3,) m, in link frame
    inertia: np.ndarray  # (3, 3) kg m^2, about the centre of mass, link-frame axes
    armature: float = 0.0  # rotor inertia reflected to the joint (Jm G^2), kg m^2


@dataclass(frozen=True)
@value_type
class Motors:
    """Motor table of Eqs. 22-23: stall torque Us (N m) and no-load speed ws (rad/s) per joint."""

    stall_torque: np.ndarray
    no_load_speed: np.ndarray


@dataclass(frozen=True)
@value_type
class Payload:
    """A rigid payload fixed to the tool frame: mass (kg), centre of mass (m) and inertia."""

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # in the tool frame, m
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about com, kg m^2


@dataclass(frozen=True)
@value_type
class RobotDescription:
    """Everything dlcc knows about an arm, validated, in SI units."""

    name: str
    description: str
    source: str
    links: tuple[Link, ...]  # empty for URDF robots
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    motors: Motors
    gravity: np.ndarray
    tool: np.ndarray  # (4, 4) tool frame in the last link frame (DH) or in `tool_parent` (URDF)
    payload: Payload = field(default_factory=Payload)
    urdf_path: Path | None = None
    tool_parent: str | None = None  # URDF only: the frame the tool is attached to
    file: str = "<memory>"
    urdf_xml: str | None = None  # URDF only: the checked document, continuous joints revolute
    urdf_armature: np.ndarray | None = None  # URDF only: reflected rotor inertia, kg m^2

    @property
    def dof(self) -> int:
        return len(self.q_min)


def bundled_robot_names() -> list[str]:
    """Names of the robots bundled with dlcc."""
    return sorted(entry.name[: -len(ROBOT_SUFFIX)]
                  for entry in resources.files("dlcc.robots").iterdir()
                  if entry.name.endswith(ROBOT_SUFFIX) and not entry.name.endswith(".motors.toml"))


def bundled_robots() -> dict[str, str]:
    """Names of the robots bundled with dlcc, with their one-line descriptions."""
    names = {}
    for entry in sorted(resources.files("dlcc.robots").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(ROBOT_SUFFIX) and not entry.name.endswith(".motors.toml"):
            with resources.as_file(entry) as path:
                data = read_toml(path)
            names[entry.name[: -len(ROBOT_SUFFIX)]] = str(data.get("description", ""))
    return names


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """Path of a bundled robot by name, or of a robot file given by path."""
    candidate = Path(name_or_path)
    if str(name_or_path) == "":
        raise InputError("robot", "name", "", "must name a bundled robot or a .toml/.urdf file")
    if candidate.suffix in (".toml", ".urdf") or path_exists(candidate):
        return candidate  # read_toml / read_text say what is wrong with it, if anything
    if str(name_or_path) not in bundled_robot_names():
        known = ", ".join(bundled_robot_names())
        raise InputError("robot", "name", str(name_or_path), f"not a bundled robot ({known}) "
                         "nor an existing .toml/.urdf file")
    entry = resources.files("dlcc.robots") / f"{name_or_path}{ROBOT_SUFFIX}"
    with resources.as_file(entry) as path:
        return Path(path)


def robot_files(name_or_path: str | Path) -> tuple[Path, ...]:
    """The files a robot is read from: its TOML file, or a URDF and its `<stem>.motors.toml`
    (dlcc reads no meshes: a URDF's geometry is not loaded)."""
    path = resolve_robot_path(name_or_path)
    if path.suffix == ".urdf":
        return path, path.with_name(path.stem + ".motors.toml")
    return (path,)


def load_description(name_or_path: str | Path,
                     overrides: Mapping[str, Any] | None = None) -> RobotDescription:
    """Load and validate a robot by bundled name or path (.toml DH file or .urdf); overrides
    set dotted paths of a TOML robot file before validation ({"links[4].armature": 0.1})."""
    path = resolve_robot_path(name_or_path)
    if path.suffix == ".urdf":
        if overrides:
            raise InputError(path, "robot overrides", dict(overrides),
                             "parameter paths address TOML robot files; edit the URDF or its "
                             "motors file instead")
        return _load_urdf_description(path)
    return parse_description(apply_overrides(read_toml(path), overrides or {}, path), path)


def parse_description(data: dict, source: str | Path) -> RobotDescription:
    """Validate a DH robot table (as read from TOML) into a RobotDescription."""
    root = Table(data, source)
    name = root.string("name")
    description = root.string("description")
    origin = root.string("source")
    gravity = root.array("gravity", (3,))
    link_tables = root.subs("links")
    if not link_tables:
        raise root.error("links", [], "needs at least one [[links]] row")
    check_joint_count(source, "links", len(link_tables))
    links, q_min, q_max, qd_max = [], [], [], []
    for row in link_tables:
        links.append(_parse_link(row))
        lo = row.number("q_min")
        hi = row.number("q_max")
        if lo >= hi:
            raise row.error("q_min", lo, f"lower joint limit must be < upper limit q_max = {hi}")
        q_min.append(lo)
        q_max.append(hi)
        qd_max.append(row.number("qd_max", exclusive_minimum=0.0))
        row.finish()
    dof = len(links)
    motors = _parse_motors(root.sub("motors"), dof)
    tool = _parse_tool(root.sub("tool", required=False))
    root.finish()
    _warn_triangle(links, source)
    return RobotDescription(
        name=name, description=description, source=origin, links=tuple(links),
        q_min=np.array(q_min), q_max=np.array(q_max), qd_max=np.array(qd_max),
        motors=motors, gravity=gravity, tool=tool, file=str(source),
    )


def check_joint_count(source: str | Path, field_name: str, count: int) -> None:
    """Refuse robots with more than MAX_JOINTS joints."""
    if count > MAX_JOINTS:
        raise InputError(source, field_name, count,
                         f"{count} joints: dlcc handles arms of at most {MAX_JOINTS} joints")


def _parse_link(row: Table) -> Link:
    mass = row.number("mass", minimum=0.0)
    inertia = row.array("inertia", (3, 3))
    check_inertia(row.source, row.name("inertia"), inertia)
    return Link(
        a=row.number("a"), alpha=row.number("alpha"), d=row.number("d"),
        theta_offset=row.number("theta_offset", 0.0), mass=mass,
        com=row.array("com", (3,)), inertia=inertia,
        armature=row.number("armature", 0.0, minimum=0.0, maximum=MAX_INERTIA),
    )


def check_inertia(source: str, field_name: str, inertia: np.ndarray) -> None:
    """Reject an inertia tensor that is not symmetric or not positive semi-definite."""
    scale = max(1.0, float(np.max(np.abs(inertia))))
    if scale > MAX_INERTIA:
        raise InputError(source, field_name, inertia.tolist(),
                         f"inertia entries must be at most {MAX_INERTIA:g} kg m^2 in size")
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * scale):
        raise InputError(source, field_name, inertia.tolist(), "inertia tensor must be symmetric")
    if np.min(np.linalg.eigvalsh(inertia)) < -1e-12 * scale or not _pinocchio_accepts(inertia):
        raise InputError(source, field_name, inertia.tolist(),
                         "inertia tensor must be positive semi-definite")


def _pinocchio_accepts(inertia: np.ndarray) -> bool:
    """Whether Pinocchio takes the tensor as a body's rotational inertia: its own test of
    positiveness is exact, so a tensor within round-off of PSD (an eigenvalue of -1e-15)
    that dlcc would accept must still pass it, or the model build fails later."""
    import pinocchio as pin

    try:
        pin.Inertia(1.0, np.zeros(3), np.asarray(inertia, dtype=float))
    except RuntimeError:
        return False
    return True


def breaks_triangle_inequality(inertia: np.ndarray) -> bool:
    """True when the principal moments violate I1 + I2 >= I3 (physically impossible body)."""
    moments = np.sort(np.linalg.eigvalsh(inertia))
    return bool(moments[0] + moments[1] < moments[2] - 1e-12 * max(1.0, moments[2]))


def _warn_triangle(links: list[Link], source: str | Path) -> None:
    for index, link in enumerate(links):
        _warn_if_impossible(link.inertia, source,
                            f"links[{index}] (joint {index + 1}) has an inertia tensor")


def _warn_if_impossible(inertia: np.ndarray, source: str | Path, what: str) -> None:
    if breaks_triangle_inequality(inertia):
        warnings.warn(
            f"{source}: {what} that breaks the triangle inequality (physically impossible, "
            "as in some published identified parameter sets); loaded as given",
            stacklevel=4,
        )


def _joint_values(table: Table, key: str, dof: int, positive: bool = True) -> np.ndarray:
    """One number per joint, every one > 0 (positive) or >= 0."""
    values = table.array(key, (-1,))
    if len(values) != dof:
        raise table.error(key, values.tolist(), f"must have one value per joint ({dof})")
    if np.any(values <= 0) if positive else np.any(values < 0):
        raise table.error(key, values.tolist(),
                          "every value must be > 0" if positive else "every value must be >= 0")
    return values


def _parse_motors(table: Table, dof: int) -> Motors:
    stall = _joint_values(table, "stall_torque", dof)
    speed = _joint_values(table, "no_load_speed", dof)
    for key, values in (("stall_torque", stall), ("no_load_speed", speed)):
        if np.any(values < MIN_MOTOR_VALUE):  # torque use tau / Us would overflow
            raise table.error(key, values.tolist(), f"every value must be >= "
                              f"{MIN_MOTOR_VALUE:g} (N m or rad/s)")
    table.finish()
    return Motors(stall_torque=stall, no_load_speed=speed)


def _parse_drive_inertia(table: Table, dof: int) -> np.ndarray:
    """Reflected rotor inertia per joint (kg m^2): `armature`, or rotor_inertia * gear_ratio^2."""
    given = [key for key in ("armature", "rotor_inertia", "gear_ratio") if table.has(key)]
    if "armature" in given and len(given) > 1:
        raise table.error("armature", table.data["armature"],
                          f"give either armature or rotor_inertia with gear_ratio, not both "
                          f"(found {', '.join(given)})")
    if len(given) == 1 and given[0] != "armature":
        raise table.error(given[0], table.data[given[0]],
                          "rotor_inertia (kg m^2, motor side) and gear_ratio go together: "
                          "armature = rotor_inertia * gear_ratio^2")
    if "armature" in given:
        armature = _joint_values(table, "armature", dof, positive=False)
    elif given:
        rotor = _joint_values(table, "rotor_inertia", dof, positive=False)
        gear = _joint_values(table, "gear_ratio", dof)
        armature = check_array(table.source, table.name("rotor_inertia"), rotor * gear**2,
                               (dof,))
    else:
        return np.zeros(dof)
    if np.any(armature > MAX_INERTIA):
        raise table.error(given[0], table.data[given[0]], f"the reflected rotor inertia "
                          f"(armature) must be at most {MAX_INERTIA:g} kg m^2 per joint")
    return armature


def _parse_tool(table: Table | None) -> np.ndarray:
    tool = np.eye(4)
    if table is None:
        return tool
    tool[:3, 3] = table.array("translation", (3,), [0.0, 0.0, 0.0])
    tool[:3, :3] = rpy_to_matrix(table.array("rpy", (3,), [0.0, 0.0, 0.0]))
    table.finish()
    return tool


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix Rz(yaw) Ry(pitch) Rx(roll) from roll, pitch, yaw in rad."""
    roll, pitch, yaw = rpy
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _load_urdf_description(path: Path) -> RobotDescription:
    """A URDF arm: kinematics and inertias from the URDF, motors from `<stem>.motors.toml`."""
    document, moving, unbounded = _check_urdf(read_text(path, MAX_URDF_BYTES), path)
    model = _urdf_model(document, path)
    joints = [str(name) for name in model.names[1:]]
    if model.nq != model.nv or len(joints) != len(moving):
        raise InputError(path, "joints", joints,
                         "only revolute, continuous and prismatic 1-DoF joints are supported")
    motor_path = path.with_name(path.stem + ".motors.toml")
    if not path_exists(motor_path):
        raise InputError(motor_path, "<file>", str(motor_path),
                         f"missing: the motor table of {path.name} must sit beside it, named "
                         f"{motor_path.name}, for example:\n{motors_template(path, joints)}")
    q_min = np.array(model.lowerPositionLimit, dtype=float)
    q_max = np.array(model.upperPositionLimit, dtype=float)
    for name in unbounded:
        index = model.joints[model.getJointId(name)].idx_q
        q_min[index], q_max[index] = -np.inf, np.inf
    root = Table(read_toml(motor_path), motor_path)
    motor_table = root.sub("motors")
    armature = _parse_drive_inertia(motor_table, model.nv)
    motors = _parse_motors(motor_table, model.nv)
    tool_parent = root.string("tool_frame", model.frames[-1].name)
    if not model.existFrame(tool_parent):
        raise root.error("tool_frame", tool_parent, "no frame of that name in the URDF")
    gravity = root.array("gravity", (3,), [0.0, 0.0, -9.81])
    tool = _parse_tool(root.sub("tool", required=False))
    description = root.string("description", f"URDF robot {path.name}")
    root.finish()
    return RobotDescription(
        name=path.stem, description=description, source=str(path), links=(),
        q_min=q_min, q_max=q_max, qd_max=np.array(model.velocityLimit), motors=motors,
        gravity=gravity, tool=tool, urdf_path=path, tool_parent=tool_parent, file=str(path),
        urdf_xml=document, urdf_armature=armature,
    )


def motors_template(path: Path, joints: list[str]) -> str:
    """A commented `<stem>.motors.toml` for the URDF at path with these moving joints."""
    each = f"one value per joint, in the order {', '.join(joints)}"
    return "\n".join([
        f"    # {path.stem}.motors.toml, beside {path.name}",
        f'    description = "..."             # optional, default "URDF robot {path.name}"',
        "    tool_frame = \"...\"              # optional: URDF frame carrying the tool "
        "(default: the last)",
        "    gravity = [0.0, 0.0, -9.81]     # optional, m/s^2 in the base frame",
        "    [motors]",
        f"    stall_torque = [...]            # Us in N m, {each}",
        f"    no_load_speed = [...]           # ws in rad/s, {each}",
        "    armature = [...]                # optional: reflected rotor inertia, kg m^2",
        "    # or rotor_inertia = [...] (kg m^2) with gear_ratio = [...]:",
        "    #    armature = rotor_inertia * gear_ratio^2",
        "    [tool]                          # optional: tool frame in tool_frame",
        "    translation = [0.0, 0.0, 0.0]   # m",
        "    rpy = [0.0, 0.0, 0.0]           # rad",
    ])


def _attribute_numbers(source: Path, where: str, element: ET.Element | None, attribute: str,
                       count: int, default: list[float] | None = None) -> np.ndarray:
    """`count` plain decimals from a URDF attribute ("0 0 1"), or the default if absent."""
    text = None if element is None else element.get(attribute)
    field_name = f"{where} {attribute}"
    if text is None:
        if default is None:
            raise InputError(source, field_name, None, "is required")
        return np.array(default, dtype=float)
    parts = re.split(r"[ \t\r\n]+", text.strip(" \t\r\n"))
    if len(parts) != count:
        raise InputError(source, field_name, text, f"must have {count} numbers")
    return np.array([parse_decimal(source, field_name, part) for part in parts])


def _check_urdf_link(source: Path, link: ET.Element) -> None:
    where = f"link '{link.get('name')}' inertial"
    inertial = link.find("inertial")
    if inertial is None:
        return  # a massless link
    origin = inertial.find("origin")
    _attribute_numbers(source, f"{where} origin", origin, "xyz", 3, [0.0, 0.0, 0.0])
    _attribute_numbers(source, f"{where} origin", origin, "rpy", 3, [0.0, 0.0, 0.0])
    mass_element = inertial.find("mass")
    if mass_element is None:
        raise InputError(source, f"{where} mass", None, "is required")
    mass = float(_attribute_numbers(source, f"{where} mass", mass_element, "value", 1)[0])
    check_number(str(source), f"{where} mass value", mass, minimum=0.0)
    element = inertial.find("inertia")
    if element is None:
        raise InputError(source, f"{where} inertia", None, "is required")
    i = {key: float(_attribute_numbers(source, f"{where} inertia", element, key, 1)[0])
         for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                       [i["ixz"], i["iyz"], i["izz"]]])
    check_inertia(str(source), f"{where} inertia", tensor)
    _warn_if_impossible(tensor, source, f"link '{link.get('name')}' has an inertia tensor")


def _check_urdf_joint(source: Path, joint: ET.Element) -> str:
    """Check one URDF joint; make a continuous joint revolute; return its (checked) type."""
    name = joint.get("name")
    where = f"joint '{name}'"
    if not name:
        raise InputError(source, "joint name", name, "every joint needs a name")
    kind = joint.get("type")
    if kind not in URDF_JOINT_TYPES:
        raise InputError(source, f"{where} type", kind,
                         f"dlcc takes {', '.join(URDF_JOINT_TYPES)} joints")
    origin = joint.find("origin")
    _attribute_numbers(source, f"{where} origin", origin, "xyz", 3, [0.0, 0.0, 0.0])
    _attribute_numbers(source, f"{where} origin", origin, "rpy", 3, [0.0, 0.0, 0.0])
    if kind == "fixed":
        return kind
    axis = _attribute_numbers(source, f"{where} axis", joint.find("axis"), "xyz", 3,
                              [1.0, 0.0, 0.0])
    if not np.max(np.abs(axis)) > 0.0:
        raise InputError(source, f"{where} axis xyz", axis.tolist(), "joint axis must be non-zero")
    if joint.find("axis") is not None:  # unit length here: Pinocchio's own |axis| overflows
        unit = axis / np.max(np.abs(axis))
        joint.find("axis").set("xyz", " ".join(repr(float(v)) for v in
                                                unit / np.linalg.norm(unit)))
    limit = joint.find("limit")
    if limit is None:
        raise InputError(source, f"{where} limit", None,
                         "a moving joint needs <limit effort=... velocity=...> (and lower < "
                         "upper unless it is continuous)")
    velocity = float(_attribute_numbers(source, f"{where} limit", limit, "velocity", 1)[0])
    check_number(str(source), f"{where} limit velocity", velocity, exclusive_minimum=0.0)
    effort = float(_attribute_numbers(source, f"{where} limit", limit, "effort", 1)[0])
    check_number(str(source), f"{where} limit effort", effort, minimum=0.0)
    if kind == "continuous":
        # Pinocchio makes a continuous joint a (cos, sin) unit-circle joint with nq = 2; dlcc
        # wants q in R^n, so it becomes revolute here and its limits +-inf in the model.
        joint.set("type", "revolute")
        limit.set("lower", "-1")
        limit.set("upper", "1")
        return kind
    lower = float(_attribute_numbers(source, f"{where} limit", limit, "lower", 1, [0.0])[0])
    upper = float(_attribute_numbers(source, f"{where} limit", limit, "upper", 1, [0.0])[0])
    if not lower < upper:
        raise InputError(source, f"{where} limit lower", lower,
                         f"lower joint limit must be < upper limit {upper}")
    return kind


def _check_urdf(text: str, source: Path) -> tuple[str, list[str], list[str]]:
    """Validate a URDF's values; returns (document with continuous joints made revolute,
    moving joint names, continuous joint names)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(source, "<file>", str(source), f"not valid XML ({exc})") from None
    if root.tag != "robot":
        raise InputError(source, "<root>", root.tag, "a URDF's root element must be <robot>")
    for link in root.findall("link"):
        _check_urdf_link(source, link)
    moving, unbounded = [], []
    for joint in root.findall("joint"):
        kind = _check_urdf_joint(source, joint)
        if kind != "fixed":
            moving.append(joint.get("name"))
        if kind == "continuous":
            unbounded.append(joint.get("name"))
    if not moving:
        raise InputError(source, "joints", 0, "needs at least one moving joint")
    check_joint_count(source, "joints", len(moving))
    return ET.tostring(root, encoding="unicode"), moving, unbounded


@contextmanager
def _stderr_captured(lines: list[str]):
    """Collect what C++ code writes to file descriptor 2 (urdfdom's error lines)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            lines.extend(capture.read().decode("utf-8", "replace").splitlines())


def _urdf_model(document: str, source: Path):
    """Pinocchio model of a checked URDF document; any urdfdom complaint refuses it."""
    import pinocchio as pin  # the URDF parser; dlcc.dynamics.rigid_body builds the model

    complaints: list[str] = []
    try:
        with _stderr_captured(complaints):
            model = pin.buildModelFromXML(document)
    except (RuntimeError, ValueError) as exc:
        raise InputError(source, "<file>", str(source), f"URDF not readable ({exc})") from None
    # urdfdom's lines read "Error:   ..." then "at line N in .../urdf_parser/..."; anything else
    # on fd 2 meanwhile (another thread's log) is passed on
    errors = [line.strip() for line in complaints if line.strip().startswith(("Error", "at line"))]
    others = [line for line in complaints if line.strip() and line.strip() not in errors]
    if others:
        print("\n".join(others), file=sys.stderr)
    if errors:
        raise InputError(source, "<file>", str(source),
                         f"URDF parser reported: {' '.join(errors)[:400]}")
    return model


def build_urdf_model(robot: RobotDescription):
    """The Pinocchio model of a URDF robot: its checked document, limits and rotor inertia."""
    import pinocchio as pin

    model = pin.buildModelFromXML(robot.urdf_xml)
    model.lowerPositionLimit = np.array(robot.q_min, dtype=float)
    model.upperPositionLimit = np.array(robot.q_max, dtype=float)
    model.armature = np.array(robot.urdf_armature, dtype=float)
    return model


def make_payload(mass_kg: float, com: np.ndarray | None = None,
                 inertia: np.ndarray | None = None, source: str = "payload") -> Payload:
    """Validated payload: mass >= 0 kg, offset from the tool frame (m), inertia about its com."""
    if isinstance(mass_kg, bool) or not isinstance(mass_kg, int | float | np.floating):
        raise InputError(source, "payload_kg", mass_kg, "must be a number")
    if not np.isfinite(mass_kg) or mass_kg < 0:
        raise InputError(source, "payload_kg", mass_kg, "payload mass must be finite and >= 0 kg")
    com_array = np.zeros(3) if com is None else check_array(source, "payload_com", com, (3,))
    inertia_array = (np.zeros((3, 3)) if inertia is None
                     else check_array(source, "payload_inertia", inertia, (3, 3)))
    check_inertia(source, "payload_inertia", inertia_array)
    return Payload(mass=float(mass_kg), com=com_array, inertia=inertia_array)


def with_payload(robot: RobotDescription, payload: Payload) -> RobotDescription:
    """A new description carrying `payload` at the tool frame (the original is unchanged)."""
    return replace(robot, payload=payload)
