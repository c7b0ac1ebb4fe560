"""Where a result came from: its scenario file and that file's SHA-256, the overrides applied
to it, the control law, and the dlcc and Pinocchio versions that computed it. Every result
carries one and writes it into its JSON record, so a folder saved from Python and one written
by the CLI hold the same record."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from dlcc.errors import InputError
from dlcc.records import value_type
from dlcc.schema.files import read_bytes

KEYS = ("scenario_file", "scenario_sha256", "overrides", "law", "robot_assumptions",
        "dlcc_version", "pinocchio_version", "robot_motors")
MAX_HASHED_BYTES = 100_000_000  # a scenario file is a few kB; a larger one is not hashed


@dataclass(frozen=True)
@value_type
class Provenance:
    """The inputs and versions behind a result ("" where unknown, e.g. an older record)."""

    scenario_file: str = ""  # the scenario file read ("<memory>" for one built in code)
    scenario_sha256: str = ""  # of that file's bytes when the result was computed
    overrides: dict[str, Any] = field(default_factory=dict)  # dotted paths set on top of it
    law: str = ""  # the control law (dlcc.control.laws)
    # what dlcc assumed rather than read about the robot (e.g. motors from URDF limits)
    robot_assumptions: tuple[str, ...] = ()
    dlcc_version: str = ""
    pinocchio_version: str = ""
    # The scenario file's text as read when the result was computed (the bytes hashed), or
    # for a scenario built in Python its fields; not in the record: the result folder holds
    # it as scenario.toml (dlcc.io.output.SCENARIO_COPY), so a report shows what was run
    # without reading the recorded path. "" for a result loaded from a folder.
    scenario_text: str = field(default="", compare=False, repr=False)
    # where the robot's joint-side drive values came from (given, the datasheet's conversion
    # through the gear, a URDF limit), one line per quantity
    robot_motors: tuple[str, ...] = ()

    @classmethod
    def of(cls, scenario, law: str | None = None,
           assumptions: Sequence[str] | None = None,
           motors: Sequence[str] | None = None) -> Provenance:
        """The provenance of a result computed now from `scenario` (a dlcc Scenario), under
        `law` (default: the scenario's own); `assumptions`: what dlcc assumed about the robot
        where the caller knows better than the scenario (a study, which sets what it varies:
        dlcc.model.description.robot_assumptions with varied paths), else the scenario's;
        `motors`: where the robot's drive values came from, where the caller holds them
        (Scenario.robot_motor_sources, which looks the robot up again, otherwise)."""
        if motors is None:
            motors = getattr(scenario, "robot_motor_sources", ())
        file = str(getattr(scenario, "file", "") or "")
        data = _file_bytes(file)
        if data is None:
            text = fields_text(scenario)
        else:
            text = data.decode("utf-8", errors="replace")
        return cls(scenario_file=file,
                   scenario_sha256="" if data is None else hashlib.sha256(data).hexdigest(),
                   overrides=dict(getattr(scenario, "overrides", {}) or {}),
                   law=law or scenario.controller.law,
                   robot_assumptions=tuple(_robot_assumptions(scenario) if assumptions is None
                                           else assumptions),
                   robot_motors=tuple(motors),
                   **versions(), scenario_text=text)

    def payload_known(self) -> bool | None:
        """Whether the control law models the payload (controller.model_payload other than
        "none"), from the overrides and the scenario's text; None where neither says (a
        result loaded from a folder: its scenario.toml holds the text)."""
        mode = self.overrides.get("controller.model_payload")
        if mode is None and self.scenario_text:
            import tomllib

            try:
                controller = tomllib.loads(self.scenario_text).get("controller", {})
            except tomllib.TOMLDecodeError:  # a scenario built in Python: its fields' text
                line = re.search(r'^controller\.model_payload = "([^"]*)"', self.scenario_text,
                                 re.MULTILINE)
                controller = {"model_payload": line.group(1)} if line else {}
            mode = (controller.get("model_payload", "none") if isinstance(controller, dict)
                    else None)
        return None if mode is None else mode != "none"

    def as_dict(self) -> dict:
        """The record's provenance keys (flat: they sit beside the result's own)."""
        return {**{key: getattr(self, key) for key in KEYS}, "overrides": dict(self.overrides),
                "robot_assumptions": list(self.robot_assumptions),
                "robot_motors": list(self.robot_motors)}

    @classmethod
    def from_dict(cls, data: dict) -> Provenance:
        """The provenance keys of a record (those missing in older records stay "")."""
        found = {key: data[key] for key in KEYS if data.get(key) is not None}
        for key in ("robot_assumptions", "robot_motors"):
            if key in found:
                found[key] = tuple(found[key])
        return cls(**found)


def _robot_assumptions(scenario) -> tuple[str, ...]:
    """What dlcc assumed about a scenario's robot (() for a scenario that cannot say)."""
    return tuple(getattr(scenario, "robot_assumptions", ()))


def _file_bytes(file: str) -> bytes | None:
    """A regular file's bytes (at most MAX_HASHED_BYTES), None if it is not one (a scenario
    in memory, a file gone, a FIFO)."""
    if not file or file == "<memory>":
        return None
    try:
        return read_bytes(file, MAX_HASHED_BYTES)
    except InputError:
        return None


def file_sha256(file: str) -> str:
    """SHA-256 (hex) of a file's bytes, "" if it is not a readable file (a scenario in
    memory)."""
    data = _file_bytes(file)
    return "" if data is None else hashlib.sha256(data).hexdigest()


def fields_text(value: Any) -> str:
    """A dataclass (a Scenario built in Python) as TOML-like text: a comment saying so, then
    one `dotted.field = value` line per field (arrays as lists, None left out)."""
    lines = [f"# {type(value).__name__} built in Python, not read from a file: its fields "
             "as dlcc held them (the dataclass's names, not always a scenario file's keys)"]

    def walk(inner: Any, prefix: str) -> None:
        if dataclasses.is_dataclass(inner) and not isinstance(inner, type):
            for f in dataclasses.fields(inner):
                walk(getattr(inner, f.name), f"{prefix}.{f.name}" if prefix else f.name)
        elif inner is not None:
            inner = inner.tolist() if hasattr(inner, "tolist") else inner  # numpy
            try:
                shown = json.dumps(dict(inner) if isinstance(inner, dict) else inner)
            except (TypeError, ValueError):
                shown = json.dumps(repr(inner))
            lines.append(f"{prefix} = {shown}")

    walk(value, "")
    return "\n".join(lines) + "\n"


_VERSIONS: dict[str, str] = {}


def versions() -> dict[str, str]:
    """dlcc's and Pinocchio's versions (Pinocchio imported here only if not yet)."""
    if not _VERSIONS:
        import pinocchio

        from dlcc import __version__

        _VERSIONS.update(dlcc_version=__version__, pinocchio_version=pinocchio.__version__)
    return dict(_VERSIONS)
