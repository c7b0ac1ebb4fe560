"""Fuzzing every loader and the CLI entry points (issue 12).

Generated inputs are valid documents with one to three mutations (a value replaced by a
nasty one, a key deleted or added, an array lengthened or shortened, bytes corrupted). The only
outcomes allowed are success or dlcc's own InputError naming the file; anything accepted must
be physically valid (finite, mass >= 0, PSD inertia, ordered limits, positive motors, bounded
steps), and a mutation that the test itself knows to be invalid (a string or a boolean where a
TOML number belongs, an unknown key) must be refused.

CI runs a few hundred examples per loader. `make fuzz` runs many more (DLCC_FUZZ_EXAMPLES per
loader) and prints the counts: generated, refused cleanly, other exceptions, accepted, and the
slowest case per loader.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import hashlib
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
import traceback
import warnings
import xml.etree.ElementTree as ET
from collections import Counter
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stage_hook import Held

from dlcc.analysis.compare import compare_run, load_joint_log
from dlcc.analysis.study_spec import MAX_POINTS, load_study
from dlcc.cli import main
from dlcc.dynamics.robot import load_robot
from dlcc.errors import InputError
from dlcc.io.output import MANIFEST
from dlcc.model.description import MAX_JOINTS, load_description
from dlcc.simulation.scenario import MAX_STEPS, load_scenario

LONG_RUN = int(os.environ.get("DLCC_FUZZ_EXAMPLES", "0"))


def examples(ci: int, long_cap: int | None = None) -> settings:
    """ci examples, or DLCC_FUZZ_EXAMPLES (at most long_cap) in a long run."""
    count = min(LONG_RUN, long_cap or LONG_RUN) if LONG_RUN else ci
    return settings(max_examples=count, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck))


DATA = Path(__file__).parent / "data"
ROBOT = tomllib.loads((resources.files("dlcc.robots") / "seed6r.toml").read_text())
URDF = (DATA / "twolink.urdf").read_text()
MOTORS = tomllib.loads((DATA / "twolink.motors.toml").read_text())
SCENARIO = {
    "name": "fuzz", "robot": "seed6r", "payload_kg": 0.5, "step": 0.001,
    "control_period": 0.001, "integrator": "rk4", "error_bound_m": 0.01,
    "control_delay_samples": 0, "initial_joint_offset": [0.0] * 6, "speed_limit_factor": 3.0,
    "controller": {"natural_frequency": 10.0, "damping_ratio": 1.0, "model_payload": "none",
                   "nominal_payload_kg": 0.0},
    "trajectory": {"type": "point-to-point", "duration": 0.05, "profile": "quintic",
                   "start": {"q": [0.0, -0.3, 0.3, 0.0, -1.0, 0.0]},
                   "goal": {"q": [0.1, -0.2, 0.4, 0.1, -0.9, 0.1]}},
    "sensors": {"encoder_resolution": 0.0, "position_noise": 0.0, "velocity_noise": 0.0,
                "seed": 0},
    "capacity": {"start_kg": 0.1, "step_kg": 0.1, "ceiling_kg": 5.0, "resolution_kg": 0.001},
    "tradeoff": {"natural_frequency": [5.0, 10.0], "damping_ratio": [1.0], "capacity": False},
}
HEADER = ["t_s"] + [f"q{j}_rad" for j in range(1, 7)]

# -- outcome bookkeeping ----------------------------------------------------------------------
COUNTS: Counter = Counter()
SLOWEST: dict[str, tuple[float, str]] = {}
OTHERS: list[str] = []
KILLS: list[str] = []  # the kill -9 / --resume trials' outcome


def outcome(loader: str, call, describe: str, *sources: str):
    """Run call(); count it; return its value or None if refused cleanly naming a source."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # triangle-inequality notes
            value = call()
    except InputError as error:
        COUNTS[loader, "refused"] += 1
        named = [s for s in sources if s in error.source or s in str(error)]
        assert named, f"{loader}: error names none of {sources}: {error}"
        assert "\n" not in str(error).split(": ", 1)[0]
        return None
    except Exception as error:  # anything else is a bug: counted in long runs, fails in CI
        COUNTS[loader, "other"] += 1
        OTHERS.append(f"{loader}: {type(error).__name__}: {error} <- {describe[:300]}")
        if not LONG_RUN:
            raise
        return None
    finally:
        COUNTS[loader, "generated"] += 1
        elapsed = time.perf_counter() - start
        if elapsed > SLOWEST.get(loader, (0.0, ""))[0]:
            SLOWEST[loader] = (elapsed, describe[:200])
    COUNTS[loader, "accepted"] += 1
    return value


def cli_outcome(loader: str, argv: list[str], describe: str) -> int:
    """Run the CLI; count exit 2 as refused, 0 and 3 (diverged) as accepted runs."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            status = main(argv)
    except SystemExit as exit_:  # argparse refusing an option's value: usage and exit 2
        status = exit_.code
    except Exception as error:
        status = None
        OTHERS.append(f"{loader}: {type(error).__name__}: {error} <- {describe[:300]}")
        if not LONG_RUN:
            raise
    elapsed = time.perf_counter() - start
    if elapsed > SLOWEST.get(loader, (0.0, ""))[0]:
        SLOWEST[loader] = (elapsed, describe[:200])
    COUNTS[loader, "generated"] += 1
    COUNTS[loader, {2: "refused", 0: "accepted", 3: "accepted"}.get(status, "other")] += 1
    return status


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    if not LONG_RUN:
        return
    lines = ["", "fuzz counts (loader: generated / refused cleanly / other exceptions / "
             "accepted / hangs; slowest case)"]
    for loader in sorted({key[0] for key in COUNTS}):
        c = {kind: COUNTS[loader, kind] for kind in ("generated", "refused", "other",
                                                      "accepted", "hang", "large, not run")}
        seconds, case = SLOWEST.get(loader, (0.0, ""))
        large = (f" (+{c['large, not run']} valid but large, loaded, not run)"
                 if c["large, not run"] else "")
        lines.append(f"  {loader}: {c['generated']} / {c['refused']} / {c['other']} / "
                     f"{c['accepted']} / {c['hang']}{large}; slowest {1e3 * seconds:.1f} ms: "
                     f"{case}")
    total = {kind: sum(v for k, v in COUNTS.items() if k[1] == kind)
             for kind in ("generated", "refused", "other", "accepted", "hang")}
    lines.append(f"  total: {total['generated']} / {total['refused']} / {total['other']} / "
                 f"{total['accepted']} / {total['hang']}")
    lines += [f"  {text}" for text in KILLS]
    lines += [f"  other: {text}" for text in OTHERS[:20]]
    print("\n".join(lines))
    path = os.environ.get("DLCC_FUZZ_REPORT")
    if path:
        Path(path).write_text("\n".join(lines) + "\n")
    assert not OTHERS, OTHERS[:5]


# -- TOML documents and their mutations -------------------------------------------------------
class Deep:
    """An array nested `depth` deep, written out only in the TOML text."""

    def __init__(self, depth: int):
        self.depth = depth

    def __repr__(self) -> str:
        return f"Deep({self.depth})"


def toml_value(value) -> str:
    if isinstance(value, Deep):
        return "[" * value.depth + "]" * value.depth
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
                if math.isinf(value) else repr(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(v)}"
                                for k, v in value.items()) + " }"
    raise TypeError(value)


def toml_document(data: dict) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in data.items())


NUMBERS = st.sampled_from([0, -0.0, -1, 1, 3, 0.5, 1e-9, 1e-320, 5e-324, 1e9, 1e154, 1e200,
                           1e308, -1e308, 2**63 - 1, -(2**63), math.nan, math.inf, -math.inf])
NOT_NUMBERS = st.one_of(
    st.sampled_from(["", "1", "1.5", "nan", "\uff11", "\u0661", "1_0", "abc", "../../x",
                     "a" * 300, "\u0000"]),
    st.booleans(), st.builds(lambda: {"x": 1.0}), st.builds(lambda: [["1"]]))
DEEP = st.integers(1, 3000).map(Deep)
NASTY = st.one_of(NUMBERS, NOT_NUMBERS, st.lists(NUMBERS, max_size=8), DEEP,
                  st.text(max_size=20))


def leaf_paths(data, prefix=()) -> list[tuple]:
    paths = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for key, value in items:
        path = prefix + (key,)
        paths.append(path)
        if isinstance(value, dict | list):
            paths += leaf_paths(value, path)
    return paths


def get(data, path):
    for key in path:
        data = data[key]
    return data


def is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@st.composite
def mutated(draw, base: dict):
    """(document, list of mutation notes, must_refuse) from 1-3 mutations of base."""
    data = copy.deepcopy(base)
    notes, wrong = [], []  # wrong: (path, value) the judge knows to be invalid
    for _ in range(draw(st.integers(1, 3))):
        paths = leaf_paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = get(data, path[:-1]), path[-1]
        kind = draw(st.sampled_from(["replace", "replace", "replace", "delete", "unknown",
                                     "resize"]))
        old = parent[key]
        try:  # what the valid document has here (a later mutation may have changed it)
            original = get(base, path)
        except (KeyError, IndexError, TypeError):
            original = None
        if kind == "replace":
            new = draw(NASTY)
            parent[key] = new
            element = isinstance(parent, list)
            # a number's place takes a TOML number only: strings, booleans and tables
            # (and, inside an array of numbers, arrays) are always wrong there
            if is_number(original) and (isinstance(new, str | bool | dict)
                                   or (element and isinstance(new, list))):
                wrong.append((path, new))
        elif kind == "delete" and isinstance(parent, dict):
            del parent[key]
        elif kind == "unknown" and isinstance(parent, dict):
            typo = [1.0]
            parent[f"{key}_typo"] = typo
            wrong.append((path[:-1] + (f"{key}_typo",), typo))
        elif kind == "resize" and isinstance(old, list):
            parent[key] = old[:-1] if draw(st.booleans()) or not old else old + [old[-1]]
        notes.append(f"{kind} {'.'.join(map(str, path))}")
    return data, notes, any(still_there(data, path, value) for path, value in wrong)


def still_there(data, path, value) -> bool:
    """True if a later mutation did not replace or remove this invalid value."""
    try:
        return get(data, path) is value
    except (KeyError, IndexError, TypeError):
        return False


def corrupted_bytes(text: str):
    """A TOML text with a few bytes replaced, inserted or deleted."""
    data = bytearray(text.encode())

    @st.composite
    def strategy(draw):
        edited = bytearray(data)
        for _ in range(draw(st.integers(1, 4))):
            at = draw(st.integers(0, len(edited) - 1))
            byte = draw(st.sampled_from([0x00, 0xFF, 0xC3, 0x22, 0x5B, 0x5D, 0x3D, 0x0A,
                                         0x2E, 0x2D, 0x65, 0x31]))
            action = draw(st.sampled_from(["set", "insert", "delete"]))
            if action == "set":
                edited[at] = byte
            elif action == "insert":
                edited.insert(at, byte)
            else:
                del edited[at]
        return bytes(edited)

    return strategy()


# -- judges of what was accepted --------------------------------------------------------------
def assert_physical_robot(description) -> None:
    dof = description.dof
    assert 1 <= dof <= MAX_JOINTS
    bounded = np.isfinite(description.q_min) | np.isfinite(description.q_max)
    assert np.all(description.q_min < description.q_max)
    assert np.all(np.isfinite(description.q_min[bounded]))
    assert np.all(np.isfinite(description.qd_max)) and np.all(description.qd_max > 0)
    for values in (description.motors.stall_torque, description.motors.no_load_speed):
        assert len(values) == dof and np.all(np.isfinite(values)) and np.all(values > 0)
    assert np.all(np.isfinite(description.gravity)) and np.all(np.isfinite(description.tool))
    for link in description.links:
        assert math.isfinite(link.mass) and link.mass >= 0
        assert np.all(np.isfinite(link.com)) and np.all(np.isfinite(link.inertia))
        assert np.allclose(link.inertia, link.inertia.T)
        assert np.min(np.linalg.eigvalsh(link.inertia)) >= -1e-9 * max(
            1.0, np.max(np.abs(link.inertia)))
        assert math.isfinite(link.armature) and link.armature >= 0


def assert_physical_model(robot) -> None:
    model = robot.model
    for inertia in model.inertias[1:]:
        assert math.isfinite(inertia.mass) and inertia.mass >= 0
        tensor = np.asarray(inertia.inertia)
        assert np.all(np.isfinite(tensor))
        assert np.min(np.linalg.eigvalsh(tensor)) >= -1e-9 * max(1.0, np.max(np.abs(tensor)))
    assert np.all(np.asarray(model.armature) >= 0)
    q = np.clip(np.zeros(robot.dof), robot.description.q_min, robot.description.q_max)
    mass = robot.mass_matrix(q)
    assert np.all(np.isfinite(mass)) and np.all(np.linalg.eigvalsh(mass) > 0)
    assert np.all(np.isfinite(robot.gravity(q)))


def assert_sensible_scenario(scenario) -> None:
    assert scenario.duration > 0 and 0 < scenario.step <= scenario.duration
    assert scenario.duration / scenario.step <= MAX_STEPS + 1
    assert scenario.control_every >= 1
    for gains in (scenario.controller.kp, scenario.controller.kd):
        assert gains.shape == (6,) and np.all(np.isfinite(gains)) and np.all(gains > 0)
    assert math.isfinite(scenario.payload_kg) and scenario.payload_kg >= 0
    assert math.isfinite(scenario.error_bound_m) and scenario.error_bound_m > 0
    assert scenario.name and scenario.name.isprintable()
    c = scenario.capacity
    assert 0 <= c.start_kg <= c.ceiling_kg and c.step_kg > 0 and c.resolution_kg > 0
    assert math.isfinite(c.ceiling_kg / c.step_kg)


def judge_robot(loader: str, path: Path, notes, must_refuse: bool, *sources: Path) -> None:
    """Load a robot from path: refused in one InputError naming a file of `sources` (path
    itself if none), or accepted only if no mutation made it invalid, and then physical."""
    robot = outcome(loader, lambda: load_robot(path), str(notes),
                    *(str(source) for source in (sources or (path,))))
    if robot is not None:
        assert not must_refuse, f"accepted although invalid: {notes}"
        assert_physical_robot(robot.description)
        assert_physical_model(robot)


# -- the loaders ------------------------------------------------------------------------------
@examples(400)
@given(case=mutated(ROBOT))
@pytest.mark.slow
def test_robot_toml(case):
    data, notes, must_refuse = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        path = folder / "robot.toml"
        path.write_text(toml_document(data))
        judge_robot("robot TOML", path, notes, must_refuse)


@examples(150)
@given(raw=corrupted_bytes(toml_document(ROBOT)))
def test_robot_toml_bytes(raw):
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        path = Path(temp) / "robot.toml"
        path.write_bytes(raw)
        robot = outcome("robot TOML bytes", lambda: load_robot(path), repr(raw[:80]), str(path))
        if robot is not None:
            assert_physical_robot(robot.description)


@examples(400)
@given(case=mutated(SCENARIO))
@pytest.mark.slow
def test_scenario_toml(case):
    data, notes, must_refuse = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        path = Path(temp) / "scenario.toml"
        path.write_text(toml_document(data))
        scenario = outcome("scenario TOML", lambda: load_scenario(path), str(notes), str(path))
        if scenario is not None:
            assert not must_refuse, f"accepted although invalid: {notes}"
            assert_sensible_scenario(scenario)


URDF_TARGETS = [(f"./{kind}[{i}]{sub}", attribute)
                for kind, count, subs in (
                    ("link", 3, [("/inertial/mass", "value")] + [
                        ("/inertial/inertia", a) for a in ("ixx", "ixy", "ixz", "iyy", "iyz",
                                                           "izz")] + [
                        ("/inertial/origin", "xyz"), ("/inertial/origin", "rpy")]),
                    ("joint", 2, [("", "type"), ("/axis", "xyz"), ("/origin", "xyz"),
                                  ("/limit", "lower"), ("/limit", "upper"),
                                  ("/limit", "velocity"), ("/limit", "effort"),
                                  ("/child", "link")]))
                for i in range(1, count + 1) for sub, attribute in subs]
ATTRIBUTE_TEXT = st.one_of(
    st.sampled_from(["nan", "inf", "abc", "", "1 2", "0 0 0", "-2.0", "1e400", "1e308",
                     "\uff11", "1_0", " 3 ", "0", "-1e-320", "continuous", "floating",
                     "fixed", "prismatic", "planar", "link1", "nowhere", "0 0 1", "1 0 0"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=12))


@st.composite
def urdf_case(draw):
    root = ET.fromstring(URDF)
    notes = []
    for _ in range(draw(st.integers(1, 3))):
        where, attribute = draw(st.sampled_from(URDF_TARGETS))
        element = root.find(where)
        if element is None:
            continue
        action = draw(st.sampled_from(["set", "set", "set", "remove-attribute",
                                       "remove-element"]))
        if action == "set":
            element.set(attribute, draw(ATTRIBUTE_TEXT))
        elif action == "remove-attribute":
            element.attrib.pop(attribute, None)
        else:
            for parent in root.iter():
                if element in list(parent):
                    parent.remove(element)
        notes.append(f"{action} {where} {attribute}")
    motors, motor_notes, must_refuse = draw(st.one_of(
        st.just((copy.deepcopy(MOTORS), [], False)), mutated(MOTORS)))
    return ET.tostring(root, encoding="unicode"), motors, notes + motor_notes, must_refuse


@examples(400)
@given(case=urdf_case())
@pytest.mark.slow
def test_urdf_with_motors(case):
    urdf, motors, notes, must_refuse = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        (folder / "arm.urdf").write_text(urdf)
        (folder / "arm.motors.toml").write_text(toml_document(motors))
        judge_robot("URDF + motors", folder / "arm.urdf", notes, must_refuse,
                    folder / "arm.urdf", folder / "arm.motors.toml")


# A URDF robot file (dlcc.model.description): the arm's URDF and motors file beside it, the
# file's own choices and set values, as `dlcc identify` writes one.
URDF_ROBOT_FILE = {
    "urdf": "arm.urdf", "name": "fuzz-urdf-file", "description": "a URDF arm with values set",
    "motors": "arm.motors.toml", "motors.viscous_friction": [0.5, 0.2],
    "motors.coulomb_friction": [0.3, 0.1],
    "links": [{"joint": "joint1", "mass": 1.2, "com": [0.25, 0.0, 0.0], "armature": 0.01},
              {"joint": "joint2", "mass": 0.8, "inertia": [[0.01, 0.0, 0.0], [0.0, 0.012, 0.0],
                                                           [0.0, 0.0, 0.012]]}]}


@examples(400)
@given(case=mutated(URDF_ROBOT_FILE))
@pytest.mark.slow
def test_urdf_robot_file(case):
    data, notes, must_refuse = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        (folder / "arm.urdf").write_text(URDF)
        (folder / "arm.motors.toml").write_text(toml_document(MOTORS))
        path = folder / "robot.toml"
        path.write_text(toml_document(data))
        judge_robot("URDF robot file", path, notes, must_refuse)


CELLS = st.one_of(
    st.floats(-10, 10).map(repr), st.integers(-5, 5).map(str),
    st.sampled_from(["1_0", "\xa01", "1\u2009", "\u0661", "nan", "inf", "", "abc", "1e999",
                     " 2 ", '"1"', "1,5", "\u0000", "a" * 200_000]),
    st.text(max_size=6))


@st.composite
def csv_case(draw):
    header = list(HEADER)
    if draw(st.integers(0, 9)) == 0:
        header[draw(st.integers(0, 6))] = draw(st.sampled_from(["", "t", "q7_rad", "x"]))
    rows = []
    t = 0.0
    for _ in range(draw(st.integers(0, 6))):
        t += draw(st.sampled_from([0.1, 0.1, 0.1, 0.0, -0.1]))
        row = [repr(t)] + [repr(0.01 * j) for j in range(6)]
        if draw(st.booleans()):
            row[draw(st.integers(0, 6))] = draw(CELLS)
        if draw(st.integers(0, 9)) == 0:
            row = row[:draw(st.integers(0, 6))]
        rows.append(row)
    text = "\n".join(",".join(r) for r in [header, *rows]) + "\n"
    if draw(st.integers(0, 9)) == 0:
        return text.encode("utf-8")[:-3] + b"\xff\xfe\n"
    return text.encode("utf-8")


@examples(400)
@given(raw=csv_case())
@pytest.mark.slow
def test_measured_csv(raw):
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        path = Path(temp) / "measured.csv"
        path.write_bytes(raw)
        log = outcome("measured CSV", lambda: load_joint_log(path), repr(raw[:120]), str(path))
        if log is not None:
            assert len(log.t) >= 2 and np.all(np.diff(log.t) > 0)
            assert np.all(np.isfinite(log.t)) and np.all(np.isfinite(log.q))
            assert log.q.shape == (len(log.t), 6)
            # every accepted data cell was plain ASCII
            assert raw.decode("ascii", errors="strict")


SUMMARY = {"robot": "seed6r", "payload_kg": 0.0, "goal_position_m": [0.5, 0.0, 0.3]}


@examples(200)
@given(case=mutated(SUMMARY), complete=st.booleans())
def test_run_folder(case, complete):
    summary, notes, must_refuse = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        run = Path(temp) / "run"
        run.mkdir()
        text = json.dumps(summary, default=lambda deep: f"@DEEP{deep.depth}@")
        (run / "summary.json").write_text(re.sub(r'"@DEEP(\d+)@"',
                                                 lambda m: "[" * int(m[1]) + "]" * int(m[1]), text))
        lines = [",".join(HEADER), "0,0,0,0,0,0,0", "0.5,0.1,0,0,0,0,0"]
        (run / "timeseries.csv").write_text("\n".join(lines) + "\n")
        if complete:
            (run / MANIFEST).write_text('{"complete": true}\n')
        comparison = outcome("run folder", lambda: compare_run(run, run / "timeseries.csv"),
                             str(notes), str(run))
        if comparison is not None:
            assert complete and isinstance(summary.get("robot"), str)
            assert is_number(summary["payload_kg"]) and summary["payload_kg"] >= 0
            assert comparison.summary["cartesian_difference_m"]["max"] == 0.0
            del must_refuse  # unknown keys are allowed in a summary (it is dlcc's own output)


# -- the CLI entry points ---------------------------------------------------------------------
@examples(10, long_cap=300)  # a valid case simulates and renders four figures: ~1 s
@given(case=mutated(SCENARIO))
def test_cli_simulate(case, capsys):
    data, notes, _ = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        path = folder / "scenario.toml"
        path.write_text(toml_document(data))
        status = cli_outcome("CLI simulate", ["simulate", str(path), "--out",
                                              str(folder / "out")], str(notes))
        err = capsys.readouterr().err
        assert status in (0, 2, 3), (status, err)
        assert "Traceback" not in err
        if status == 2:
            assert err.startswith("dlcc: error: ") and str(path) in err, err
        if status == 0:
            assert (folder / "out" / MANIFEST).is_file()


@examples(60)
@given(case=mutated(ROBOT), payload=st.sampled_from(["0", "1.5", "-1", "nan", "1e308", "x"]))
def test_cli_export_mjcf(case, payload, capsys):
    data, notes, _ = case
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        path = folder / "robot.toml"
        path.write_text(toml_document(data))
        argv = ["export-mjcf", str(path), str(folder / "robot.xml"), "--payload-kg", payload]
        status = cli_outcome("CLI export-mjcf", argv, str(notes) + f" payload {payload}")
        err = capsys.readouterr().err
        assert status in (0, 2), (status, err)
        assert "Traceback" not in err
        assert (status == 0) == (folder / "robot.xml").is_file()


@pytest.mark.slow  # needs every loader above, some of them slow
def test_fuzz_runs_every_loader_and_nothing_else_escaped():
    """Sanity of the harness itself: every loader above was exercised in this module."""
    if not COUNTS:
        pytest.skip("run with the whole module")
    loaders = {key[0] for key in COUNTS}
    assert {"robot TOML", "scenario TOML", "URDF + motors", "URDF robot file", "measured CSV",
            "run folder"} <= loaders
    assert not OTHERS
    assert load_description("seed6r").dof == 6


# -- issue 21: studies, threshold, motor sizing, --set, --resume, output paths -----------------
# The oracle, from the README: a command exits 0 with a complete result folder (manifest
# complete, a study's points.csv one row per point and the nominal), 3 when a simulation
# diverged, or 2 with one line "dlcc: error: ..." naming the file or the option; never a
# traceback, never a hang (every in-process call runs under CASE_TIME_LIMIT_S), and no input
# file is changed by any command.
CASE_TIME_LIMIT_S = float(os.environ.get("DLCC_FUZZ_CASE_LIMIT_S", "120"))
FAST = {"until_s": 0.05}  # s of twolink-ptp: a (partial) simulation of 50 steps
# searches judge whole motions: twolink held at its goal for 0.05 s, 50 steps
SHORT_MOTION = {"hold_after_s": 0.0,
                "trajectory": {"type": "hold", "duration": 0.05, "at": {"q": [0.6, 0.9]}}}
SHORT_SET = ["--set", "hold_after_s=0", "--set",
             'trajectory={ type = "hold", duration = 0.05, at = { q = [0.6, 0.9] } }']
STUDY_BASES = {
    "grid": {"name": "fuzz-grid", "scenario": "twolink-ptp", "type": "grid",
             "compute": "simulation", "set": dict(FAST),
             "parameters": [{"path": "payload_kg", "values": [0.0, 0.2]},
                            {"name": "wn", "path": ["controller.natural_frequency"],
                             "spread": "factor", "values": [0.9, 1.1]}]},
    "monte-carlo": {"name": "fuzz-mc", "scenario": "twolink-ptp", "type": "monte-carlo",
                    "compute": "simulation", "set": dict(FAST),
                    "monte_carlo": {"samples": 3, "seed": 1, "invalid": "redraw",
                                    "max_redraws": 5},
                    "parameters": [{"path": "robot.links[*].mass", "spread": "factor",
                                    "distribution": "normal", "std": 0.1},
                                   {"path": "payload_kg", "distribution": "uniform",
                                    "low": 0.0, "high": 0.5}]},
    "sensitivity": {"name": "fuzz-sens", "scenario": "twolink-ptp", "type": "sensitivity",
                    "compute": "simulation", "set": dict(FAST), "sensitivity": {"change": 0.2},
                    "parameters": [{"path": "robot.links[0].mass", "spread": "factor"},
                                   {"path": "controller.natural_frequency", "low": 10.0,
                                    "high": 20.0}]},
    "motor-sizing": {"name": "fuzz-sizing", "scenario": "twolink-ptp", "type": "motor-sizing",
                     "set": dict(SHORT_MOTION),
                     "motor_sizing": {"target_kg": 0.5, "scale_speed": False,
                                                         "gain_factor": 1.25, "low": 0.5,
                                                         "high": 4.0, "tolerance": 0.05}},
}
MAX_RUN_POINTS = 40  # larger valid studies are loaded and judged, not run (they are slow, not hung)


class Hang(BaseException):
    """A case that ran past CASE_TIME_LIMIT_S (a BaseException: no except clause of dlcc's
    may swallow it)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise Hang in this (main) thread after `seconds`."""
    def expire(signum, frame):
        raise Hang

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def limited_cli(surface: str, argv: list[str], describe: str, capsys) -> tuple[int | None, str]:
    """The CLI on argv under the time limit, counted; (status, stderr). Exit 2 counts as
    refused, 0 and 3 as accepted, a time-out as a hang, anything else as other."""
    start = time.perf_counter()
    status: int | None = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            with time_limit(CASE_TIME_LIMIT_S):
                status = main(argv)
    except SystemExit as exit_:  # argparse refusing an option's value: usage and exit 2
        status = exit_.code
    except Hang:
        COUNTS[surface, "hang"] += 1
        OTHERS.append(f"{surface}: hang (> {CASE_TIME_LIMIT_S:g} s) <- {describe[:300]}")
        status = None
    except Exception as error:
        frame = traceback.extract_tb(error.__traceback__)[-1]  # where it was raised
        OTHERS.append(f"{surface}: {type(error).__name__}: {error} (at "
                      f"{Path(frame.filename).name}:{frame.lineno}) <- {describe[:300]}")
        if not LONG_RUN:
            raise
    elapsed = time.perf_counter() - start
    if elapsed > SLOWEST.get(surface, (0.0, ""))[0]:
        SLOWEST[surface] = (elapsed, describe[:200])
    COUNTS[surface, "generated"] += 1
    COUNTS[surface, {2: "refused", 0: "accepted", 3: "accepted"}.get(status, "other")] += 1
    err = capsys.readouterr().err
    judge_exit(surface, status, err, describe)
    return status, err


def judge_exit(surface: str, status, err: str, describe: str) -> None:
    """Exit 2 is one error line (a usage line before it from argparse), never a traceback."""
    problems = []
    if "Traceback" in err:
        problems.append("a traceback")
    if status == 2:
        lines = [line for line in err.splitlines() if line.startswith("dlcc")]
        if not lines or not (lines[-1].startswith("dlcc: error: ") or "error:" in lines[-1]):
            problems.append(f"exit 2 without an error line: {err[-300:]!r}")
        elif err.startswith("dlcc: error: ") and err.count("\n") != 1:
            problems.append(f"exit 2 with more than one line: {err[:300]!r}")
    if problems:
        OTHERS.append(f"{surface}: {'; '.join(problems)} <- {describe[:300]}")
        if not LONG_RUN:
            raise AssertionError(problems)


def digests(paths) -> dict[str, str]:
    """SHA-256 (or what the entry is) of each path: inputs must be the same after a command."""
    found = {}
    for path in map(Path, paths):
        if path.is_symlink() or not path.exists():
            found[str(path)] = "link" if path.is_symlink() else "missing"
        elif path.is_fifo():
            found[str(path)] = "fifo"
        elif path.is_dir():
            found.update(digests(sorted(path.rglob("*"))))
        else:
            found[str(path)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def judge_study_folder(out: Path, spec) -> None:
    """A complete study folder: manifest complete, study.json complete, every point once."""
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["complete"] is True, manifest
    if spec.kind == "motor-sizing":
        assert (out / "motor_sizing.json").is_file()
        return
    record = json.loads((out / "study.json").read_text())
    assert record["status"] == "complete", record["status"]
    with open(out / "points.csv", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(int(r["index"]) for r in rows) == list(range(-1, spec.point_count)), (
        [r["index"] for r in rows])


PATH_TEXT = st.sampled_from([
    "payload_kg", "controller.natural_frequency", "robot.links[0].mass", "robot.links.mass",
    "robot.links[9].mass", "robot.links[*].mass", "robot.motors.stall_torque",
    "robot.motors.stall_torque[1]", "controler.damping_ratio", "trajectory.duration",
    "duration", "until_s", "hold_after_s", "trajectory.turns", "links[0]", "a..b", "", ".",
    "robot.", "capacity.resolution_kg",
    "sensors.position_noise", "robot.links[0].inertia", "x" * 300, "payload.inertia_per_kg"])


@examples(100)
@given(kind=st.sampled_from(sorted(STUDY_BASES)), data=st.data())
def test_study_toml(kind, data):
    case, notes, must_refuse = data.draw(mutated(STUDY_BASES[kind]))
    rows = case.get("parameters")
    if (data.draw(st.integers(0, 4)) == 0 and isinstance(rows, list) and rows
            and isinstance(rows[0], dict)):
        case["parameters"][0]["path"] = data.draw(PATH_TEXT)  # paths beyond the valid ones
        notes.append(f"path {case['parameters'][0]['path']!r}")
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        path = Path(temp) / "study.toml"
        path.write_text(toml_document(case))
        spec = outcome("study TOML", lambda: load_study(path), str(notes), str(path))
        if spec is not None:
            assert not must_refuse, f"accepted although invalid: {notes}"
            assert 0 <= spec.point_count <= MAX_POINTS
            for parameter in spec.parameters:
                for number in (*parameter.values, parameter.low, parameter.high,
                               parameter.mean, parameter.std):
                    assert number is None or math.isfinite(number)
                if parameter.low is not None and parameter.high is not None:
                    assert math.isfinite(parameter.high - parameter.low)


@examples(12, long_cap=1000)
@given(kind=st.sampled_from(sorted(STUDY_BASES)), data=st.data())
def test_cli_study(kind, data, capsys):
    case, notes, _ = data.draw(mutated(STUDY_BASES[kind]))
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        path, out = Path(temp) / "study.toml", Path(temp) / "out"
        path.write_text(toml_document(case))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                spec = load_study(path)
        except InputError:
            spec = None
        if spec is not None and spec.point_count > MAX_RUN_POINTS:
            COUNTS["CLI study", "large, not run"] += 1
            return
        before = digests([path])
        status, err = limited_cli("CLI study", ["study", str(path), "--out", str(out),
                                                "--no-plots"], str(notes), capsys)
        assert digests([path]) == before
        if status == 0 and spec is not None:
            judge_study_folder(out, spec)
        if status == 2 and err.startswith("dlcc: error: "):
            assert str(path) in err or "command line" in err or "study" in err, err


THRESHOLD_NUMBERS = st.one_of(  # half plausible numbers, half nasty ones
    st.sampled_from(["0", "0.1", "0.5", "1", "2", "5", "20"]),
    st.sampled_from(["-1", "1e-300", "1e300", "1e308", "-1e308", "1.7976931348623157e308",
                     "nan", "inf", "-inf", "5e-324", "1e-12", "x", "", "9" * 400]))


@examples(15, long_cap=1000)
@given(path=st.lists(PATH_TEXT, min_size=1, max_size=3), low=THRESHOLD_NUMBERS,
       high=THRESHOLD_NUMBERS, tolerance=st.one_of(st.none(), THRESHOLD_NUMBERS),
       payload=THRESHOLD_NUMBERS, spread=st.sampled_from(["value", "factor"]))
def test_cli_threshold(path, low, high, tolerance, payload, spread, capsys):
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        argv = ["threshold", "twolink-ptp", *(f"--path={p}" for p in path), f"--low={low}",
                f"--high={high}", f"--payload-kg={payload}", "--spread", spread,
                *([f"--tolerance={tolerance}"] if tolerance is not None else []),
                *SHORT_SET, "--out", str(Path(temp) / "out"), "--no-plots"]
        status, _ = limited_cli("CLI threshold", argv, " ".join(argv[1:]), capsys)
        if status == 0:
            record = json.loads((Path(temp) / "out" / "threshold.json").read_text())
            assert float(record["low"]) < float(record["high"])
            assert len(record["evaluations"]) <= 2 + 200  # the bisection's bound


@examples(6, long_cap=300)
@given(target=THRESHOLD_NUMBERS, gain=st.one_of(st.none(), THRESHOLD_NUMBERS),
       speed=st.booleans(), override=st.one_of(st.none(), st.sampled_from([
           "robot.motors.stall_torque=[1e308, 1e308]", "robot.motors.stall_torque=[0.001, 20]",
           "capacity.ceiling_kg=1e308", "capacity.resolution_kg=10", "payload_kg=1e308",
           "robot.links[0].armature=9223372036854775807", "sensors.position_noise=1e200"])))
def test_cli_motor_sizing(target, gain, speed, override, capsys):
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        argv = ["motor-sizing", "twolink-ptp", f"--target-kg={target}",
                *([f"--gain-factor={gain}"] if gain is not None else []),
                *(["--scale-speed"] if speed else []), *SHORT_SET,
                *(["--set", override] if override else []),
                "--out", str(Path(temp) / "out"), "--no-plots"]
        status, _ = limited_cli("CLI motor-sizing", argv, " ".join(argv[1:]), capsys)
        if status == 0:
            assert json.loads((Path(temp) / "out" / MANIFEST).read_text())["complete"]


SET_VALUES = st.one_of(
    st.sampled_from(["1", "0.5", "-1", "nan", "inf", "1e308", "1e-320", "true", '"x"', "[]",
                     "[1, 2]", "[[1]]", "{ a = 1 }", "9" * 30, "9" * 5000, "[" * 3000 + "]" * 3000,
                     "{a=" * 500 + "1" + "}" * 500, "", "=", "fl", "mujoco", "a" * 20_000]),
    st.floats().map(repr), st.text(max_size=10))


@examples(25, long_cap=1500)
@given(sets=st.lists(st.tuples(PATH_TEXT, SET_VALUES), min_size=1, max_size=3),
       raw=st.sampled_from(["", "=1", "payload_kg", "a.=1", ".a=1", " = "]))
def test_cli_set(sets, raw, capsys):
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        pairs = [f"{key}={value}" for key, value in sets] + ([raw] if raw else [])
        argv = ["simulate", "twolink-ptp", *(a for p in pairs for a in ("--set", p)),
                "--set", "until_s=0.05", "--out", str(Path(temp) / "out"), "--no-plots"]
        status, _ = limited_cli("CLI --set", argv, " ".join(pairs)[:300], capsys)
        if status in (0, 3):
            assert json.loads((Path(temp) / "out" / MANIFEST).read_text())["complete"]


@pytest.fixture(scope="module")
def finished_study(tmp_path_factory):
    """A finished grid study folder (4 points and the nominal) and its study file."""
    folder = tmp_path_factory.mktemp("fuzz-study")
    path = folder / "study.toml"
    path.write_text(toml_document(STUDY_BASES["grid"]))
    assert main(["study", str(path), "--out", str(folder / "out"), "--no-plots"]) == 0
    return path, folder / "out"


JSON_NASTY = st.one_of(NUMBERS, NOT_NUMBERS, st.just(None), st.lists(NUMBERS, max_size=3))


@examples(20, long_cap=1500)
@given(target=st.sampled_from(["points.csv", "points.csv", "study.json", MANIFEST]),
       data=st.data())
def test_cli_resume_tampered(finished_study, target, data, capsys):
    study, original = finished_study
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        out = Path(temp) / "out"
        shutil.copytree(original, out)
        path = out / target
        how = data.draw(st.sampled_from(["bytes", "truncate", "json", "line"]))
        raw = path.read_bytes()
        if how == "bytes":
            edited = bytearray(raw)
            for _ in range(data.draw(st.integers(1, 4))):
                at = data.draw(st.integers(0, len(edited) - 1))
                edited[at] = data.draw(st.sampled_from([0x00, 0xFF, 0x2C, 0x0A, 0x22, 0x2D,
                                                        0x39, 0x7B]))
            path.write_bytes(bytes(edited))
        elif how == "truncate":
            path.write_bytes(raw[:data.draw(st.integers(0, len(raw)))])
        elif how == "json" and target != "points.csv":
            record = json.loads(raw)
            key = data.draw(st.sampled_from(sorted(record)))
            record[key] = data.draw(JSON_NASTY)
            path.write_text(json.dumps(record))
        else:
            lines = raw.decode().splitlines(keepends=True)
            line = data.draw(st.sampled_from([
                "7,ok,1,,0.0,1.0,0.1,0.1,0.1,1,false,true,true,\n", "1,ok\n",
                "-5,ok,1,,0.0,1.0,0.1,0.1,0.1,1,false,true,true,\n",
                "1,bogus,1,,0.0,1.0,0.1,0.1,0.1,1,false,true,true,\n",
                "1,ok," + "9" * 200_000 + "\n", "\x00\n", '"unclosed\n']))
            path.write_text("".join(lines) + line)
        describe = f"{target} {how}"
        status, _ = limited_cli("CLI --resume tampered",
                                ["study", str(study), "--out", str(out), "--resume",
                                 "--no-plots"], describe, capsys)
        if status == 0:
            judge_study_folder(out, load_study(study))


OUT_KINDS = ("new", "scenario file", "scenario folder", "fifo", "symlink", "file", "cwd",
             "foreign folder", "dlcc folder", "below a file", "run folder", "measured file",
             "dev null")


@examples(20, long_cap=1000)
@given(command=st.sampled_from(["simulate", "study", "compare", "export-mjcf", "threshold"]),
       kind=st.sampled_from(OUT_KINDS))
def test_cli_output_paths(finished_study, command, kind, capsys, monkeypatch):
    _, study_out = finished_study
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        folder = Path(temp)
        inputs = folder / "inputs"
        inputs.mkdir()
        scenario = inputs / "s.toml"
        scenario.write_text(Path(load_scenario("twolink-ptp").file).read_text())
        study = inputs / "study.toml"
        study.write_text(toml_document({**STUDY_BASES["grid"], "scenario": str(scenario)}))
        run = folder / "run"
        shutil.copytree(study_out, run)  # a dlcc folder (a study's: compare refuses it)
        measured = inputs / "measured.csv"
        measured.write_text("t_s,q1_rad,q2_rad\n0,0,0\n0.1,0,0\n")
        (folder / "file").write_text("x")
        (folder / "foreign").mkdir()
        (folder / "foreign" / "notes.txt").write_text("mine")
        out = {"new": folder / "new", "scenario file": scenario, "scenario folder": inputs,
               "fifo": folder / "fifo", "symlink": folder / "link", "file": folder / "file",
               "cwd": folder, "foreign folder": folder / "foreign", "dlcc folder": run,
               "below a file": folder / "file" / "out", "run folder": run,
               "measured file": measured, "dev null": Path(os.devnull)}[kind]
        if kind == "fifo":
            os.mkfifo(out)
        if kind == "symlink":
            out.symlink_to(folder / "foreign")
        monkeypatch.chdir(folder)
        argv = {"simulate": ["simulate", str(scenario), "--set", "until_s=0.05"],
                "study": ["study", str(study)],
                "compare": ["compare", str(run), str(measured)],
                "export-mjcf": ["export-mjcf", "twolink"],
                "threshold": ["threshold", str(scenario), "--path", "payload_kg", "--low=0",
                              "--high=0.5", "--payload-kg=0", *SHORT_SET,
                              "--tolerance=0.1"]}[command]
        argv = [*argv, str(out)] if command == "export-mjcf" else [*argv, "--out", str(out)]
        if command != "export-mjcf":
            argv.append("--no-plots")
        watched = [inputs, folder / "file", folder / "foreign", folder / "fifo",
                   folder / "link"]
        if command == "export-mjcf":  # writes the one file it is told to: not an input
            watched.append(out)
        before = digests(watched)
        status, _ = limited_cli("CLI output paths", argv, f"{command} --out {kind}", capsys)
        after = digests(watched)
        if command == "export-mjcf" and status == 0:
            before.pop(str(out), None)
            after.pop(str(out), None)
        assert after == before, f"{command} --out {kind} changed an input or a foreign file"
        if kind == "dev null":
            assert Path(os.devnull).is_char_device()
        if status == 0 and command != "export-mjcf":
            assert json.loads((out / MANIFEST).read_text())["complete"]


# -- inspect, law parameters, the [robot] table --------------------------------------------------
# Issue 27. The oracle as above: exit 0 (or 3) or one error line with exit 2, no traceback, no
# hang; an accepted law has every parameter finite and within its stated bound (LAW_BOUNDS)
# and runs a few steps without an overflow warning (make fuzz turns those into errors); a
# value the judge knows to be wrong (not a finite number, or beyond its bound) is refused.
POSE_TEXT = st.one_of(
    st.sampled_from(["--", "", ",", "0,0", "0.5,-0.5", "1,2,3", "nan,0", "0,inf", "1e308,0",
                     "-3.2,0", " 0 , 0 ", "0;0", "0x1,0", "\uff11,0", "0,0,", "-,-", "1e,0"]),
    st.lists(st.one_of(st.floats().map(repr), st.text(max_size=5)), max_size=4).map(",".join),
    st.text(max_size=12))
ROBOT_NAME = st.one_of(
    st.sampled_from(["twolink", "seed6r", "puma560", "no-such-robot", "", "../x.toml",
                     os.devnull, "/etc/hostname", str(DATA / "twolink.urdf"), "twolink.toml",
                     "robots/../twolink", "a" * 300, "example-robot-data:nowhere"]),
    st.text(max_size=12))


@examples(30, long_cap=2000)
@given(robot=ROBOT_NAME, pose=st.one_of(st.none(), POSE_TEXT))
def test_cli_inspect(robot, pose, capsys):
    argv = ["inspect", "--", robot] if pose is None else ["inspect", f"--pose={pose}", "--",
                                                          robot]
    status, _ = limited_cli("CLI inspect", argv, repr(argv)[:300], capsys)
    assert status in (0, 2)


# A valid value of each kind of law key (dlcc.control.laws.Key.kind) on twolink-ptp (2 joints):
# the law's settings are drawn from the registry, each key of its table [controller.LAW] given
# or left out, so a law added to LAWS is fuzzed with its own keys
TWOLINK_DOF = 2
KIND_VALUES = {
    "joints": st.one_of(st.floats(0.05, 50.0), st.lists(st.floats(0.05, 50.0),
                                                        min_size=TWOLINK_DOF,
                                                        max_size=TWOLINK_DOF)),
    "positive": st.floats(0.1, 100.0), "mass": st.floats(0.0, 5.0),
    "state-weight": st.lists(st.floats(1e-3, 1e6), min_size=2 * TWOLINK_DOF,
                             max_size=2 * TWOLINK_DOF),
    "input-weight": st.one_of(st.floats(1e-6, 10.0), st.lists(
        st.floats(1e-6, 10.0), min_size=TWOLINK_DOF, max_size=TWOLINK_DOF))}
LAW_VALUES = st.one_of(NUMBERS, NOT_NUMBERS, st.lists(NUMBERS, min_size=1, max_size=3),
                       st.floats(allow_nan=True, allow_infinity=True))


def law_key(path: str):
    """The registry's Key of a [controller.LAW] override path (None: a [controller] key)."""
    from dlcc.control.laws import LAWS

    parts = path.split(".")
    if len(parts) != 3 or parts[1] not in LAWS:
        return None
    return LAWS[parts[1]].Settings.KEYS[parts[2]]


def beyond_its_bound(path: str, value) -> bool:
    """True for a value the loader must refuse at override `path`: not a finite number (or a
    list of them), or one beyond the key's stated bound (in size, for a weight), or a negative
    diagonal weight."""
    from dlcc.simulation.scenario import LAW_BOUNDS

    key = path.rsplit(".", 1)[1]
    values = value if isinstance(value, list) else [value]
    if not values or not all(is_number(v) for v in values):
        return True
    if any(not math.isfinite(float(v)) for v in values):
        return True
    spec = law_key(path)
    if spec is not None and spec.kind in ("state-weight", "input-weight"):
        return any(abs(float(v)) > LAW_BOUNDS[key][0] or float(v) < 0 for v in values)
    return any(float(v) > LAW_BOUNDS[key][0] for v in values)


@st.composite
def law_case(draw):
    """(overrides of twolink-ptp, notes, must_refuse): a law of the registry, some of its own
    keys at valid values, 1-3 of the controller's and the law's parameters replaced by extreme
    values."""
    from dlcc.control.laws import LAWS

    law = draw(st.sampled_from(tuple(LAWS)))
    overrides = {"controller.law": law, "until_s": 0.02}
    if draw(st.booleans()):  # the gains as kp and kd, not natural_frequency
        overrides.update({"controller.natural_frequency": None,
                          "controller.damping_ratio": None, "controller.kp": 225.0,
                          "controller.kd": 30.0})
    for key, spec in LAWS[law].Settings.KEYS.items():
        if draw(st.booleans()):
            overrides[f"controller.{law}.{key}"] = draw(KIND_VALUES[spec.kind])
    keys = [k for k, v in overrides.items() if k.startswith("controller.") and v is not None
            and k != "controller.law"] + ["controller.nominal_payload_kg"]
    keys += [f"controller.{law}.{key}" for key in LAWS[law].Settings.KEYS
             if f"controller.{law}.{key}" not in keys]
    notes, must_refuse = [f"law = {law}"], False
    for key in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3, unique=True)):
        value = draw(LAW_VALUES)
        overrides[key] = value
        notes.append(f"{key} = {value!r}"[:80])
        must_refuse |= beyond_its_bound(key, value)
    return overrides, notes, must_refuse


def _accepted_weight_is_valid(kind: str, value: np.ndarray, dof: int, notes) -> None:
    """A Riccati weight the loader accepted: symmetric, the state weight positive
    semi-definite with a positive definite position block, the input weight positive
    definite."""
    matrix = np.diag(value) if np.ndim(value) == 1 else np.asarray(value)
    assert np.allclose(matrix, matrix.T), (kind, notes)
    eigenvalues = np.linalg.eigvalsh(matrix)
    if kind == "state-weight":
        assert eigenvalues[0] >= -1e-9 * max(abs(eigenvalues[-1]), 1.0), notes
        assert np.linalg.eigvalsh(matrix[:dof, :dof])[0] > 0, notes
    else:
        assert eigenvalues[0] > 0, notes


@examples(60, long_cap=3000)
@given(case=law_case())
def test_law_parameters(case):
    from dlcc.control.laws import LAWS
    from dlcc.simulation.runner import simulate
    from dlcc.simulation.scenario import LAW_BOUNDS

    overrides, notes, must_refuse = case
    scenario = outcome("law parameters", lambda: load_scenario("twolink-ptp", overrides),
                       str(notes), "twolink-ptp")
    if scenario is None:
        return
    assert not must_refuse, f"accepted although invalid: {notes}"
    c = scenario.controller
    for key, value in {"kp": c.kp, "kd": c.kd,
                       "nominal_payload_kg": c.nominal_payload_kg}.items():
        assert np.all(np.isfinite(value)) and np.all(np.asarray(value) >= 0), (key, notes)
        assert np.all(np.asarray(value) <= LAW_BOUNDS[key][0]), (key, value, notes)
    for name, law in LAWS.items():  # every law's settings, as the registry lists them
        settings = c.law_settings(name)
        for key, spec in law.Settings.KEYS.items():
            value = getattr(settings, spec.attribute)
            if value is None:
                continue
            assert np.all(np.isfinite(value)), (name, key, notes)
            assert np.all(np.abs(value) <= LAW_BOUNDS[key][0]), (name, key, value, notes)
            if spec.kind in ("state-weight", "input-weight"):
                _accepted_weight_is_valid(spec.kind, np.asarray(value, float), len(c.kp), notes)
            else:
                assert np.all(np.asarray(value) >= spec.minimum), (name, key, value, notes)
    result = outcome("law parameters (run)", lambda: simulate(scenario), str(notes),
                     "twolink-ptp")
    if result is not None and result.status == "ok":
        assert math.isfinite(result.metrics.max_torque_ratio), notes


ROBOT_TABLE = {"name": str(DATA / "twolink.urdf"), "tip": "link2", "locked_joints": {},
               "motors": str(DATA / "twolink.motors.toml")}
ROBOT_TABLE_VALUES = st.one_of(
    st.sampled_from(["base", "link1", "link2", "joint1", "joint2", "nowhere", "", "urdf",
                     "twolink", "seed6r", str(DATA / "twolink.urdf"),
                     str(DATA / "twolink.motors.toml"), os.devnull, "../x.toml"]),
    st.builds(lambda v: {"joint1": v}, NUMBERS), st.builds(lambda v: {"joint9": v}, NUMBERS),
    st.builds(lambda: {"joint1": 0.0, "joint2": 0.0}), NUMBERS, NOT_NUMBERS,
    st.text(max_size=20))


@st.composite
def robot_table_case(draw):
    """A scenario's [robot] table (a URDF arm's name, tip, locked joints, motors file) with
    1-3 keys replaced, deleted or added."""
    table = dict(ROBOT_TABLE)
    notes = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from([*ROBOT_TABLE, "tool", "nmae"]))
        if draw(st.integers(0, 4)) == 0:
            table.pop(key, None)
            notes.append(f"delete {key}")
        else:
            table[key] = draw(ROBOT_TABLE_VALUES)
            notes.append(f"{key} = {table[key]!r}"[:80])
    return table, notes


@examples(40, long_cap=2000)
@given(case=robot_table_case())
def test_scenario_robot_table(case):
    table, notes = case
    overrides = {"robot": table, "until_s": 0.02}
    # an error in a file the table names (its motors file, its URDF) names that file
    named_files = tuple(str(v) for v in table.values() if isinstance(v, str) and v)
    scenario = outcome("scenario [robot] table",
                       lambda: load_scenario("twolink-ptp", overrides), str(notes),
                       "twolink", "robot", "command line", *named_files)
    if scenario is not None:
        robot = load_robot(scenario.robot, overrides=scenario.robot_overrides)
        assert robot.dof == 2 and np.all(robot.description.motors.stall_torque > 0), notes
        assert_physical_robot(robot.description)


# -- kill -9 and --resume -----------------------------------------------------------------------
KILL_TRIALS = int(os.environ.get("DLCC_FUZZ_KILL_TRIALS", "0"))


@pytest.mark.skipif(not KILL_TRIALS, reason="long run only (DLCC_FUZZ_KILL_TRIALS)")
def test_kill_9_and_resume_give_the_uninterrupted_points(tmp_path):
    """kill -9 a study at a random moment, --resume it: points.csv identical to the
    uninterrupted study's, every trial."""
    base = {**STUDY_BASES["monte-carlo"], "set": {"until_s": 1.0},
            "monte_carlo": {"samples": 60, "seed": 3, "invalid": "redraw", "max_redraws": 5}}
    path = tmp_path / "study.toml"
    path.write_text(toml_document(base))
    command = [sys.executable, "-m", "dlcc.cli", "study", str(path), "--no-plots", "--out"]
    start = time.perf_counter()
    subprocess.run([*command, str(tmp_path / "reference")], check=True, timeout=600,
                   capture_output=True)
    seconds = time.perf_counter() - start
    reference = (tmp_path / "reference" / "points.csv").read_bytes()
    points = len(reference.splitlines()) - 1  # the nominal among them
    rng = np.random.default_rng(21)
    identical = interrupted = 0
    for trial in range(KILL_TRIALS):
        out = tmp_path / f"trial{trial}"
        # killed while held at a random point's report (dlcc.stages): mid-study on any
        # machine, with that many points recorded, not after a delay that a faster one
        # outruns
        kill_at = int(rng.integers(1, points))
        fifos = tmp_path / f"fifo{trial}"
        fifos.mkdir()
        held = Held([*command, str(out)], fifos, stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL)
        try:
            for reported in range(1, kill_at + 1):
                pid = held.until("point")
                if reported < kill_at:
                    held.go(pid)
            held.process.kill()
        finally:
            held.close()
        record = out / "study.json"
        unfinished = record.is_file() and json.loads(record.read_text())["status"] == "running"
        interrupted += unfinished
        resumed = [*command, str(out)] + (["--resume"] if record.is_file() else [])
        subprocess.run(resumed, check=True, timeout=600, capture_output=True)
        same = (out / "points.csv").read_bytes() == reference
        identical += same
        COUNTS["kill -9 / --resume", "generated"] += 1
        COUNTS["kill -9 / --resume", "accepted" if same else "other"] += 1
    KILLS.append(f"kill -9 / --resume: {KILL_TRIALS} trials, {interrupted} killed mid-study, "
          f"{identical} identical to the uninterrupted study (which takes {seconds:.1f} s)")
    print("\n" + KILLS[-1])
    assert interrupted == KILL_TRIALS, f"{interrupted} of {KILL_TRIALS} killed mid-study"
    assert identical == KILL_TRIALS, f"{identical} of {KILL_TRIALS} identical"


# -- the generated-code cache -------------------------------------------------------------------
# A cached twolink engine library (issue 27), its SHA-256 record and its folders mutated: bytes
# truncated or flipped, another arm's library put in its place, files removed, modes and owners
# changed. engine_library either returns the library verified, as found or rebuilt (its bytes
# are then dlcc's genuine build), or refuses cleanly (GeneratedCacheUnusable, one line) exactly
# where a folder or file is not the user's or is writable by others; never another exception,
# a crash (a mutated file is never dlopen'ed) or a hang. Counted as "generated cache": refused,
# accepted (used or rebuilt), other, hangs.
CACHE_TARGETS = ("library", "record", "generated", "dlcc", "home")
CACHE_MUTATIONS = st.one_of(
    st.tuples(st.just("truncate"), st.sampled_from(CACHE_TARGETS[:2]),
              st.floats(0.0, 1.0)),
    st.tuples(st.just("flip"), st.sampled_from(CACHE_TARGETS[:2]), st.floats(0.0, 1.0),
              st.integers(1, 255)),
    st.tuples(st.just("other arm"), st.booleans()),  # its record too, or not
    st.tuples(st.just("remove"), st.sampled_from(CACHE_TARGETS[:2])),
    st.tuples(st.just("mode"), st.sampled_from(CACHE_TARGETS),
              st.sampled_from([0o700, 0o600, 0o000, 0o755, 0o644, 0o720, 0o702, 0o777,
                               0o1777])),
    st.tuples(st.just("owner"), st.sampled_from(CACHE_TARGETS), st.sampled_from([0, 65534])))


@pytest.fixture(scope="module")
def cache_genuine(tmp_path_factory) -> CacheFiles:
    """twolink's genuine engine library and record, and another arm's, as bytes."""
    import dataclasses

    from dlcc.dynamics.generated import engine_library, record_path
    from dlcc.dynamics.robot import Robot

    built = tmp_path_factory.mktemp("fuzz-cache")
    arm = load_robot("twolink")
    links = list(arm.description.links)
    links[0] = dataclasses.replace(links[0], a=links[0].a + 0.0123)
    other = engine_library(Robot(dataclasses.replace(arm.description, links=tuple(links))),
                           cache=built)
    library = engine_library(arm, cache=built)
    return CacheFiles({"name": library.name.encode(), "library": library.read_bytes(),
                       "record": record_path(library).read_bytes(), "other": other.read_bytes(),
                       "other record": record_path(other).read_bytes()})


class CacheFiles(dict):
    """The genuine files' bytes (shown by name in a failing example, not byte by byte)."""

    def __repr__(self) -> str:
        return "CacheFiles(twolink's and another arm's library and record)"


def cache_untrusted(home: Path, library: Path, record: Path) -> bool:
    """Whether the cache's state breaks the trust rules (restated here as the oracle)."""
    import stat

    writable = stat.S_IWGRP | stat.S_IWOTH
    for path in (home.parent, home):
        info = path.stat()
        if info.st_uid not in (0, os.geteuid()) or (info.st_mode & writable
                                                     and not info.st_mode & stat.S_ISVTX):
            return True
    # a record without its library verifies nothing: a build replaces it
    checked = (library, record) if library.exists() else ()
    for path in (home / "dlcc", home / "dlcc" / "generated", *checked):
        if path.exists() and (path.stat().st_uid != os.geteuid() or path.stat().st_mode
                              & writable):
            return True
    return False


@pytest.mark.skipif(os.geteuid() != 0, reason="owner mutations need root (os.chown)")
@given(mutations=st.lists(CACHE_MUTATIONS, min_size=1, max_size=3))
@examples(8, long_cap=400)  # a rebuild compiles twolink's library: ~0.3 s
@pytest.mark.slow
def test_generated_cache(mutations, cache_genuine):
    from dlcc.dynamics.generated import engine_library, record_path
    from dlcc.errors import GeneratedCacheUnusable

    arm = load_robot("twolink")
    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        home = Path(temp) / "xdg"
        folder = home / "dlcc" / "generated"
        folder.mkdir(parents=True)
        for level in (home, home / "dlcc", folder):
            level.chmod(0o700)
        library = folder / cache_genuine["name"].decode()
        record = record_path(library)
        library.write_bytes(cache_genuine["library"])
        record.write_bytes(cache_genuine["record"])
        library.chmod(0o700)
        record.chmod(0o600)
        paths = {"library": library, "record": record, "generated": folder,
                 "dlcc": home / "dlcc", "home": home}
        for mutation in mutations:
            kind, *values = mutation
            path = paths.get(values[0]) if values and isinstance(values[0], str) else None
            if kind in ("truncate", "flip", "mode", "owner") and not path.exists():
                continue
            if kind == "truncate":
                data = path.read_bytes()
                path.write_bytes(data[:int(values[1] * len(data))])
            elif kind == "flip":
                data = bytearray(path.read_bytes())
                if data:
                    data[min(int(values[1] * len(data)), len(data) - 1)] ^= values[2]
                    path.write_bytes(bytes(data))
            elif kind == "other arm":
                library.write_bytes(cache_genuine["other"])
                if values[0]:
                    record.write_bytes(cache_genuine["other record"])
            elif kind == "remove":
                path.unlink(missing_ok=True)
            elif kind == "mode":
                path.chmod(values[1])
            else:
                os.chown(path, values[1], values[1])
        must_refuse = cache_untrusted(home, library, record)
        previous = os.environ.get("XDG_CACHE_HOME")
        os.environ["XDG_CACHE_HOME"] = str(home)
        describe = repr(mutations)
        start = time.perf_counter()
        try:
            with time_limit(CASE_TIME_LIMIT_S):
                found = engine_library(arm)
            COUNTS["generated cache", "accepted"] += 1
            assert not must_refuse, f"an untrusted cache was loaded from: {describe}"
            assert found == library
            assert library.read_bytes() == cache_genuine["library"], describe
            # its SHA-256 recorded (the name after it is for people: a cut name is harmless)
            assert record.read_bytes().split()[0] == cache_genuine["record"].split()[0]
        except GeneratedCacheUnusable as error:
            COUNTS["generated cache", "refused"] += 1
            assert "\n" not in str(error) and "Errno" not in str(error), str(error)
            assert must_refuse, f"a trusted cache was refused: {error} <- {describe}"
        except Hang:
            COUNTS["generated cache", "hang"] += 1
            OTHERS.append(f"generated cache: hang (> {CASE_TIME_LIMIT_S:g} s) <- {describe}")
        except AssertionError:
            raise
        except Exception as error:  # anything else is a bug: counted in long runs, fails in CI
            COUNTS["generated cache", "other"] += 1
            OTHERS.append(f"generated cache: {type(error).__name__}: {error} <- {describe}")
            if not LONG_RUN:
                raise
        finally:
            COUNTS["generated cache", "generated"] += 1
            elapsed = time.perf_counter() - start
            if elapsed > SLOWEST.get("generated cache", (0.0, ""))[0]:
                SLOWEST["generated cache"] = (elapsed, describe[:200])
            if previous is None:
                os.environ.pop("XDG_CACHE_HOME", None)
            else:
                os.environ["XDG_CACHE_HOME"] = previous
            for path in (home, home / "dlcc", folder):  # let the folder be removed
                with contextlib.suppress(OSError):
                    os.chown(path, 0, 0)
                    path.chmod(0o700)
# -- the report --------------------------------------------------------------------------------
# `dlcc report` on a small valid result folder (a capacity search with its figure and its
# scenario copy), mutated: a record field set to a nasty value or to a path outside (a file
# holding a secret line, /dev/zero, a FIFO), the manifest's bytes corrupted, the figure
# replaced by random bytes, a truncated or huge PNG, a FIFO or a link outside, the scenario
# copy likewise. The oracle: exit 0 with a page that embeds only the folder's own valid PNGs
# and nothing of any file outside it, or exit 2 with one line and no report written; never a
# traceback, never a hang (a FIFO opened for reading would wait: the time limit catches it).
REPORT_SECRET = "dlcc-fuzz-report-secret"
REPORT_ENTRIES = ("capacity.json", MANIFEST, "capacity.png", "scenario.toml")
REPORT_HOW = ("json field", "bytes", "truncate", "random", "huge", "fifo", "link outside",
              "link to /dev/zero", "delete", "valid png")


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory):
    """A capacity folder of twolink (one payload above the 0.1 kg ceiling: quick), with
    capacity.png and scenario.toml."""
    out = tmp_path_factory.mktemp("fuzz-report") / "capacity"
    assert main(["capacity", "twolink-ptp", "--set", "capacity.ceiling_kg=0.1", "--set",
                 "capacity.start_kg=0.1", "--out", str(out)]) == 0
    assert (out / "capacity.png").is_file() and (out / "scenario.toml").is_file()
    return out


def _png_of(width: int, height: int) -> bytes:
    import io

    import matplotlib.image

    buffer = io.BytesIO()
    matplotlib.image.imsave(buffer, np.zeros((height, width, 3)), format="png")
    return buffer.getvalue()


@examples(40, long_cap=2000)
@given(entry=st.sampled_from(REPORT_ENTRIES), how=st.sampled_from(REPORT_HOW), data=st.data())
def test_cli_report_tampered(report_folder, entry, how, data, capsys):
    import base64

    from dlcc.report import MAX_FIGURE_BYTES, check_png

    with tempfile.TemporaryDirectory(prefix="dlcc-fuzz-") as temp:
        outside = Path(temp) / "outside.txt"
        outside.write_text(f"{REPORT_SECRET}\n")
        fifo = Path(temp) / "fifo"
        os.mkfifo(fifo)
        folder = Path(temp) / "capacity"
        shutil.copytree(report_folder, folder)
        path = folder / entry
        raw = path.read_bytes()
        if how == "json field" and entry.endswith(".json"):
            record = json.loads(raw)
            key = data.draw(st.sampled_from(sorted(record) + ["scenario_file", "robot"]))
            record[key] = data.draw(st.one_of(JSON_NASTY, st.sampled_from(
                [str(outside), "/etc/passwd", "/dev/zero", str(fifo), "twolink", ""])))
            path.write_text(json.dumps(record))
        elif how in ("bytes", "json field"):
            edited = bytearray(raw)
            for _ in range(data.draw(st.integers(1, 4))):
                edited[data.draw(st.integers(0, len(edited) - 1))] = data.draw(
                    st.integers(0, 255))
            path.write_bytes(bytes(edited))
        elif how == "truncate":
            path.write_bytes(raw[:data.draw(st.integers(0, len(raw)))])
        elif how == "random":
            path.write_bytes(data.draw(st.binary(max_size=2000)))
        elif how == "huge":  # a sparse file past the figure cap, a PNG's head and end
            with open(path, "wb") as handle:
                handle.write(raw[:-12])
                handle.truncate(MAX_FIGURE_BYTES + 100)
                handle.seek(MAX_FIGURE_BYTES + 88)
                handle.write(raw[-12:])
        elif how in ("fifo", "link outside", "link to /dev/zero", "delete"):
            path.unlink()
            if how == "fifo":
                os.mkfifo(path)
            elif how == "link outside":
                path.symlink_to(outside)
            elif how == "link to /dev/zero":
                path.symlink_to("/dev/zero")
        else:  # another valid PNG beside the figure
            (folder / "extra.png").write_bytes(_png_of(data.draw(st.integers(1, 40)),
                                                       data.draw(st.integers(1, 40))))
        describe = f"{entry} {how}"
        status, _ = limited_cli("CLI report tampered", ["report", str(folder)], describe,
                                capsys)
        report = folder / "report.html"
        if status == 2:
            assert not report.exists(), describe
        elif status == 0:
            text = report.read_text(encoding="utf-8")
            assert REPORT_SECRET not in text and "root:x:0" not in text, describe
            own = {p.read_bytes() for p in folder.glob("*.png")
                   if not p.is_symlink() and p.is_file()}
            for source in re.findall(r'src="data:image/png;base64,([^"]*)"', text):
                image = base64.b64decode(source, validate=True)
                check_png(Path("embedded.png"), image)  # a whole PNG
                # the folder's own, or drawn from its results where it holds none
                assert image in own or (not own and "drawn for this report" in text), describe
        else:
            assert status is None and LONG_RUN, (status, describe)  # counted as other/hang
