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

import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from dlcc.errors import InputError
from dlcc.schema import Table, check_array, read_toml

ROBOT_SUFFIX = ".toml"


@dataclass(frozen=True)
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
class Motors:
    """Motor table of Eqs. 22-23: stall torque Us (N m) and no-load speed ws (rad/s) per joint."""

    stall_torque: np.ndarray
    no_load_speed: np.ndarray


@dataclass(frozen=True)
class Payload:
    """A rigid payload fixed to the tool frame: mass (kg), centre of mass (m) and inertia."""

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # in the tool frame, m
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about com, kg m^2


@dataclass(frozen=True)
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

    @property
    def dof(self) -> int:
        return len(self.q_min)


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
    if candidate.suffix in (".toml", ".urdf") or candidate.exists():
        if not candidate.exists():
            raise InputError(candidate, "<file>", str(candidate), "file does not exist")
        return candidate
    entry = resources.files("dlcc.robots") / f"{name_or_path}{ROBOT_SUFFIX}"
    if not entry.is_file():
        known = ", ".join(bundled_robots())
        raise InputError("robot", "name", str(name_or_path), f"not a bundled robot ({known}) "
                         "nor an existing .toml/.urdf file")
    with resources.as_file(entry) as path:
        return Path(path)


def load_description(name_or_path: str | Path) -> RobotDescription:
    """Load and validate a robot by bundled name or path (.toml DH file or .urdf)."""
    path = resolve_robot_path(name_or_path)
    if path.suffix == ".urdf":
        return _load_urdf_description(path)
    return parse_description(read_toml(path), path)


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


def _parse_link(row: Table) -> Link:
    mass = row.number("mass", minimum=0.0)
    inertia = row.array("inertia", (3, 3))
    check_inertia(row.source, row.name("inertia"), inertia)
    return Link(
        a=row.number("a"), alpha=row.number("alpha"), d=row.number("d"),
        theta_offset=row.number("theta_offset", 0.0), mass=mass,
        com=row.array("com", (3,)), inertia=inertia,
        armature=row.number("armature", 0.0, minimum=0.0),
    )


def check_inertia(source: str, field_name: str, inertia: np.ndarray) -> None:
    """Reject an inertia tensor that is not symmetric or not positive semi-definite."""
    scale = max(1.0, float(np.max(np.abs(inertia))))
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * scale):
        raise InputError(source, field_name, inertia.tolist(), "inertia tensor must be symmetric")
    if np.min(np.linalg.eigvalsh(inertia)) < -1e-12 * scale:
        raise InputError(source, field_name, inertia.tolist(),
                         "inertia tensor must be positive semi-definite")


def breaks_triangle_inequality(inertia: np.ndarray) -> bool:
    """True when the principal moments violate I1 + I2 >= I3 (physically impossible body)."""
    moments = np.sort(np.linalg.eigvalsh(inertia))
    return bool(moments[0] + moments[1] < moments[2] - 1e-12 * max(1.0, moments[2]))


def _warn_triangle(links: list[Link], source: str | Path) -> None:
    for index, link in enumerate(links):
        if breaks_triangle_inequality(link.inertia):
            warnings.warn(
                f"{source}: links[{index}] (joint {index + 1}) has an inertia tensor that breaks "
                "the triangle inequality (physically impossible, as in some published "
                "identified parameter sets); loaded as given",
                stacklevel=3,
            )


def _parse_motors(table: Table, dof: int) -> Motors:
    stall = table.array("stall_torque", (-1,))
    speed = table.array("no_load_speed", (-1,))
    for key, values in (("stall_torque", stall), ("no_load_speed", speed)):
        if len(values) != dof:
            raise table.error(key, values.tolist(), f"must have one value per joint ({dof})")
        if np.any(values <= 0):
            raise table.error(key, values.tolist(), "every value must be > 0")
    table.finish()
    return Motors(stall_torque=stall, no_load_speed=speed)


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
    import pinocchio as pin  # the URDF parser; the model itself is built in dlcc.dynamics

    motor_path = path.with_name(path.stem + ".motors.toml")
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise InputError(path, "<file>", str(path), f"URDF not readable ({exc})") from None
    root = Table(read_toml(motor_path), motor_path)
    motors = _parse_motors(root.sub("motors"), model.nv)
    tool_parent = root.string("tool_frame", model.frames[-1].name)
    if not model.existFrame(tool_parent):
        raise root.error("tool_frame", tool_parent, "no frame of that name in the URDF")
    gravity = root.array("gravity", (3,), [0.0, 0.0, -9.81])
    tool = _parse_tool(root.sub("tool", required=False))
    description = root.string("description", f"URDF robot {path.name}")
    root.finish()
    if model.nq != model.nv:
        raise InputError(path, "joints", model.nq, "only revolute/prismatic 1-DoF joints supported")
    return RobotDescription(
        name=path.stem, description=description, source=str(path), links=(),
        q_min=np.array(model.lowerPositionLimit), q_max=np.array(model.upperPositionLimit),
        qd_max=np.array(model.velocityLimit), motors=motors, gravity=gravity, tool=tool,
        urdf_path=path, tool_parent=tool_parent, file=str(path),
    )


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
