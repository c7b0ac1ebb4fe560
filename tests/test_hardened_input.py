"""Issue 21, hardened input II: each class of failure an independent fuzz run found on the
surfaces added in 0.3 (studies, threshold, motor sizing, --set, --resume, output paths),
reproduced as the README's promise: exit 0 with valid outputs, or exit 2 with one line
naming the file, the field, the value and the rule; nothing lost, no hang, no traceback."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from dlcc.cli import main
from dlcc.errors import InputError
from dlcc.io.output import MANIFEST, check_output_folder
from dlcc.model.description import resolve_robot_path
from dlcc.simulation.scenario import load_scenario

DATA = Path(__file__).parent / "data"
SHORT = ["--set", "until_s=0.3"]


def refused(capsys, argv, *named) -> str:
    """Run the CLI: exit 2 and one line on stderr naming each of `named`."""
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, (status, err)
    assert err.startswith("dlcc: error: ") and err.count("\n") == 1, err
    for text in named:
        assert text in err, (text, err)
    return err


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A finished `dlcc simulate` folder of twolink-ptp (0.3 s)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(["simulate", "twolink-ptp", "--out", str(out), "--no-plots", *SHORT]) == 0
    return out


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def study_file(folder: Path, body: str, name: str = "study.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(body))
    return path


GRID = """
name = "small"
scenario = "{scenario}"
type = "grid"
compute = "simulation"
[set]
until_s = 0.3
[[parameters]]
path = "payload_kg"
values = [0.0, 0.1]
"""


# -- 1. an output folder that is also an input --------------------------------------------------
def test_compare_onto_its_own_run_folder_is_refused(run_folder, tmp_path, capsys):
    measured = tmp_path / "measured.csv"
    shutil.copy(run_folder / "timeseries.csv", measured)
    before = tree(run_folder)
    refused(capsys, ["compare", str(run_folder), str(measured), "--out", str(run_folder)],
            "--out", str(run_folder), "input")
    assert tree(run_folder) == before


def test_output_folder_holding_the_scenario_file_is_refused(run_folder, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(run_folder, run)
    scenario = run / "mine.toml"
    shutil.copy(load_scenario("twolink-ptp").file, scenario)
    before = tree(run)
    refused(capsys, ["simulate", str(scenario), "--out", str(run), "--no-plots"],
            "--out", "mine.toml")
    assert tree(run) == before
    refused(capsys, ["study", str(study_file(run, GRID.format(scenario=scenario), "s.toml")),
                     "--out", str(run)], "--out")


def test_export_mjcf_onto_its_robot_file_is_refused(tmp_path, capsys):
    robot = tmp_path / "arm.toml"
    shutil.copy(resolve_robot_path("twolink"), robot)
    before = robot.read_bytes()
    refused(capsys, ["export-mjcf", str(robot), str(robot)], "field 'out'", "arm.toml")
    assert robot.read_bytes() == before


def test_overlap_helper_refuses_a_folder_holding_an_input(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / MANIFEST).write_text('{"complete": true}\n')
    with pytest.raises(InputError, match="holds the input"):
        check_output_folder(tmp_path / "out", inputs=[tmp_path / "out" / "a" / "b.toml"])
    check_output_folder(tmp_path / "out", inputs=[tmp_path / "elsewhere.toml"])  # no overlap


# -- 2. --resume after a URDF robot's motors file changed ---------------------------------------
def urdf_scenario(folder: Path) -> Path:
    shutil.copy(DATA / "twolink.urdf", folder / "arm.urdf")
    shutil.copy(DATA / "twolink.motors.toml", folder / "arm.motors.toml")
    text = Path(load_scenario("twolink-ptp").file).read_text()
    path = folder / "arm-ptp.toml"
    path.write_text(text.replace('robot = "twolink"', 'robot = "arm.urdf"'))
    return path


def test_resume_after_the_motors_file_changed_is_refused(tmp_path, capsys):
    scenario = urdf_scenario(tmp_path)
    study = study_file(tmp_path, GRID.format(scenario=scenario))
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--no-plots"]) == 0, (
        capsys.readouterr().err)
    recorded = json.loads((out / "study.json").read_text())["inputs"]
    assert {Path(p).name for p in recorded} == {"study.toml", "arm-ptp.toml", "arm.urdf",
                                                 "arm.motors.toml"}
    capsys.readouterr()
    motors = tmp_path / "arm.motors.toml"
    motors.write_text(motors.read_text().replace("50.0", "55.0"))
    points = (out / "points.csv").read_bytes()
    refused(capsys, ["study", str(study), "--out", str(out), "--resume"], "arm.motors.toml",
            "changed")
    assert (out / "points.csv").read_bytes() == points


# -- 3. output onto a FIFO or a device ----------------------------------------------------------
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_output_onto_a_fifo_is_refused(tmp_path, capsys):
    fifo = tmp_path / "pipe.xml"
    os.mkfifo(fifo)
    refused(capsys, ["export-mjcf", "twolink", str(fifo)], "pipe.xml", "not a regular file")
    refused(capsys, ["simulate", "twolink-ptp", "--out", str(fifo), "--no-plots"], "FIFO")
    assert fifo.is_fifo()


# -- 4. searches that never end -----------------------------------------------------------------
def test_bisection_tolerance_below_the_float_spacing_is_refused(capsys):
    refused(capsys, ["threshold", "twolink-ptp", "--path", "trajectory.duration", "--low",
                     "1e10", "--high", "2e10", "--payload-kg", "0", "--tolerance", "1e-300"],
            "tolerance", "float spacing")


def test_a_tolerance_wider_than_a_subnormal_interval_ends_the_search(tmp_path, capsys):
    status = main(["threshold", "twolink-ptp", "--path", "payload_kg", "--low=0",
                   "--high=5e-324", "--payload-kg=0", "--tolerance=5", "--set", "hold_after_s=0",
                   "--out", str(tmp_path / "o"), "--no-plots"])
    assert status == 0, capsys.readouterr().err
    record = json.loads((tmp_path / "o" / "threshold.json").read_text())
    assert record["status"] == "passes-at-low" and len(record["evaluations"]) == 2


def test_grid_of_2_to_the_65_points_is_refused_at_parse_time(tmp_path, capsys):
    body = GRID.format(scenario="twolink-ptp").split("[[parameters]]")[0] + "".join(
        f'[[parameters]]\nname = "p{i}"\npath = "payload_kg"\nvalues = [0.0, 0.1]\n'
        for i in range(65))
    refused(capsys, ["study", str(study_file(tmp_path, body))], "parameters", "at most 100000")


def test_a_worker_count_that_would_fork_thousands_is_refused(capsys):
    refused(capsys, ["study", "seed6r-uncertainty", "--workers", "100000"], "--workers", "512")


# -- 5. workers die with their parent -----------------------------------------------------------
def children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.add(int(entry.name))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc, PR_SET_PDEATHSIG")
def test_study_workers_die_when_the_parent_is_killed(tmp_path):
    """kill -9 of a `--workers 2` study once both workers have started and are held
    (dlcc.stages' "worker" stage, so the study cannot end first on any machine): each worker
    ends within 1 s of the parent's end, killed by the kernel (SIGKILL: PR_SET_PDEATHSIG) or
    by its watchdog (EXIT_ORPHANED on the death pipe's end-of-file). Either may come first:
    the kernel closes a dying process's files, which ends the pipe, before it signals the
    children, so a worker whose watchdog thread runs first exits with status 1 (seen on a
    loaded machine); test_executors tests each way alone."""
    from stage_hook import Held, adopting_orphans, ends, watch

    study = study_file(tmp_path, GRID.format(scenario="twolink-ptp"))
    with adopting_orphans():  # the orphaned workers become ours: their exit status reads
        held = Held([sys.executable, "-m", "dlcc.cli", "study", str(study), "--out",
                     str(tmp_path / "out"), "--workers", "2", "--no-plots"], tmp_path,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            workers: set[int] = set()
            while len(workers) < 2:
                stage, pid = held.next()
                if stage == "worker":
                    workers.add(pid)
                else:
                    held.go(pid)
            assert workers == children(held.process.pid)
            watched = watch(workers)
            held.process.kill()
            held.process.wait()
            parent_gone = time.monotonic()
            ended = ends(watched)
        finally:
            held.close()
    from dlcc.analysis.executors import EXIT_ORPHANED

    for status, _ in ended.values():
        killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
        orphaned = os.WIFEXITED(status) and os.WEXITSTATUS(status) == EXIT_ORPHANED
        assert killed or orphaned, status
    # both come before the parent's wait returns, and take milliseconds
    # (measured: ~10 ms idle): 1 s, the bound, leaves a loaded or 3x slower machine
    # a margin of tens
    assert max(when for _, when in ended.values()) - parent_gone < 1.0


# -- 6. tracebacks ------------------------------------------------------------------------------
def test_a_path_missing_its_row_index_is_refused(tmp_path, capsys):
    refused(capsys, ["simulate", "twolink-ptp", "--set", "robot.links.mass=1", "--no-plots",
                     "--out", str(tmp_path / "o")], "links", "row")
    with pytest.raises(InputError, match="row"):
        load_scenario("twolink-ptp").replace("robot.links.mass", 1.0)
    body = GRID.format(scenario="twolink-ptp").replace('path = "payload_kg"',
                                                       'path = "robot.links.mass"')
    refused(capsys, ["study", str(study_file(tmp_path, body))], "robot.links.mass")


def test_payload_inertia_pinocchio_refuses_is_refused_by_the_loader():
    tensor = [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, -1e-13]]
    with pytest.raises(InputError, match="positive semi-definite"):
        load_scenario("twolink-ptp", {"payload.inertia_per_kg": tensor})


@pytest.mark.parametrize("argv", [
    ["threshold", "twolink-ptp", "--path", "controller.natural_frequency", "--low=-1e308",
     "--high", "1e308", "--payload-kg", "0"],
])
def test_search_ranges_that_overflow_are_refused(argv, capsys):
    refused(capsys, argv, "high", "overflows")


@pytest.mark.parametrize("parameter", [
    'distribution = "uniform"\nlow = -1e308\nhigh = 1e308',
])
def test_monte_carlo_range_that_overflows_is_refused(parameter, tmp_path, capsys):
    body = GRID.format(scenario="twolink-ptp").replace('type = "grid"', 'type = "monte-carlo"'
                                                       '\n[monte_carlo]\nsamples = 2\nseed = 0')
    body = body.replace("values = [0.0, 0.1]", parameter)
    refused(capsys, ["study", str(study_file(tmp_path, body))], "high", "overflows")


def test_grid_range_that_overflows_is_refused(tmp_path, capsys):
    body = GRID.format(scenario="twolink-ptp").replace(
        "values = [0.0, 0.1]", "start = -1e308\nstop = 1e308\ncount = 3")
    refused(capsys, ["study", str(study_file(tmp_path, body))], "stop", "overflows")


def test_motor_sizing_range_that_overflows_is_refused(tmp_path, capsys):
    body = """
    name = "sizing"
    scenario = "twolink-ptp"
    type = "motor-sizing"
    [motor_sizing]
    target_kg = 0.5
    low = 1e-300
    high = 1e308
    tolerance = 1e-300
    """
    refused(capsys, ["study", str(study_file(tmp_path, body))], "study.toml",
            "motor_sizing.tolerance")


def test_integers_of_thousands_of_digits_are_refused(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    text = Path(load_scenario("twolink-ptp").file).read_text()
    scenario.write_text(text.replace("payload_kg = 0.0", "payload_kg = " + "9" * 5000))
    refused(capsys, ["simulate", str(scenario), "--no-plots"], "s.toml", "64 bits")
    scenario.write_text(text.replace("payload_kg = 0.0", "payload_kg = " + "9" * 30))
    refused(capsys, ["simulate", str(scenario), "--no-plots"], "payload_kg", "64 bits")
    refused(capsys, ["simulate", "twolink-ptp", "--set", "payload_kg=" + "9" * 5000],
            "--set")


def test_tables_thousands_of_levels_deep_are_refused(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    text = Path(load_scenario("twolink-ptp").file).read_text()
    scenario.write_text(text + "\n[" + ".".join(["a"] * 5000) + "]\nx = 1\n")
    refused(capsys, ["simulate", str(scenario), "--no-plots"], "s.toml", "nested")
    study = GRID.format(scenario="twolink-ptp") + "\n[set." + ".".join(["a"] * 5000) + "]\n"
    refused(capsys, ["study", str(study_file(tmp_path, study))], "nested")
    refused(capsys, ["simulate", "twolink-ptp", "--set", "x=" + "[" * 3000 + "]" * 3000],
            "--set")


@pytest.fixture(scope="module")
def finished_study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    study = study_file(folder, GRID.format(scenario="twolink-ptp"))
    assert main(["study", str(study), "--out", str(folder / "out"), "--no-plots"]) == 0
    return study, folder / "out"


@pytest.mark.parametrize("tamper", ["utf8", "huge", "index", "columns", "spec", "inputs"])
def test_a_tampered_study_folder_is_refused_on_resume(finished_study, tamper, tmp_path,
                                                      capsys):
    study, original = finished_study
    out = tmp_path / "out"
    shutil.copytree(original, out)
    points, record = out / "points.csv", out / "study.json"
    lines = points.read_text().splitlines(keepends=True)
    if tamper == "utf8":
        points.write_bytes(points.read_bytes()[:-5] + b"\xff\xfe\n")
    elif tamper == "huge":
        points.write_text("".join(lines) + "1,ok," + "9" * 200_000 + "\n")
    elif tamper == "index":
        points.write_text("".join(lines) + lines[-1].replace("1,", "7,", 1))
    elif tamper == "columns":
        points.write_text("".join(lines) + "1,ok\n")
    else:
        data = json.loads(record.read_text())
        data[tamper] = ["not", "a", "table"]
        record.write_text(json.dumps(data))
    capsys.readouterr()
    refused(capsys, ["study", str(study), "--out", str(out), "--resume", "--no-plots"],
            "points.csv" if tamper not in ("spec", "inputs") else "study.json")


# -- 7. figures of values near the float maximum ------------------------------------------------
def test_a_figure_beyond_the_plottable_range_is_a_warning_and_the_study_complete(tmp_path,
                                                                               capsys):
    body = GRID.format(scenario="twolink-ptp").replace(
        'path = "payload_kg"', 'path = "error_bound_m"').replace(
        "values = [0.0, 0.1]", "values = [1e307, 1.7e308]")
    out = tmp_path / "out"
    assert main(["study", str(study_file(tmp_path, body)), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("dlcc: warning: figure") and "plottable range" in err, err
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["complete"] and manifest["files"] == ["points.csv", "scenario.toml",
                                                          "study.json"]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "points.csv", "scenario.toml",
                                                     "study.json"]
    record = json.loads((out / "study.json").read_text())
    assert record["status"] == "complete" and record["summary"]["points"] == 2


# -- 8. accepted nonsense -----------------------------------------------------------------------
@pytest.mark.parametrize(("override", "field"), [
    ("capacity.resolution_kg=10.0", "capacity.resolution_kg"),
    (f"robot.links[0].armature={2**63 - 1}", "links[0].armature"),
    ("sensors.position_noise=1e200", "sensors.position_noise"),
    ("sensors.velocity_noise=1e200", "sensors.velocity_noise"),
])
def test_nonsense_values_are_refused(override, field, tmp_path, capsys):
    refused(capsys, ["capacity", "twolink-ptp", "--set", override, "--out",
                     str(tmp_path / "o"), "--no-plots"], field)


def test_motors_too_small_for_the_torque_use_are_refused(tmp_path, capsys):
    refused(capsys, ["motor-sizing", "twolink-ptp", "--target-kg=0.5", "--gain-factor=5e-324",
                     "--out", str(tmp_path / "o"), "--no-plots"], "gain_factor", "0.001")
    refused(capsys, ["simulate", "twolink-ptp", "--set",
                     "robot.motors.stall_torque=[1e-300, 20]", "--no-plots", "--out",
                     str(tmp_path / "s")], "motors.stall_torque", "1e-09")


def test_compare_of_a_run_whose_summary_names_another_arm_is_refused(run_folder, tmp_path,
                                                                     capsys):
    run = tmp_path / "run"
    assert main(["simulate", "paper-ptp", "--out", str(run), "--no-plots", *SHORT]) == 0
    summary = json.loads((run / "summary.json").read_text())
    summary["robot"] = "twolink"
    (run / "summary.json").write_text(json.dumps(summary))
    capsys.readouterr()
    refused(capsys, ["compare", str(run), str(run / "timeseries.csv"), "--out",
                     str(tmp_path / "cmp")], "timeseries.csv", "joint 3")


def test_misspelled_second_linked_path_refuses_the_study(tmp_path, capsys):
    body = GRID.format(scenario="twolink-ptp").replace(
        'path = "payload_kg"', 'path = ["controller.natural_frequency", "controler.damping"]'
    ).replace("values = [0.0, 0.1]", "values = [10.0, 12.0]")
    refused(capsys, ["study", str(study_file(tmp_path, body))], "controler.damping")


def test_summary_statistics_of_values_near_the_float_maximum_stay_finite():
    from dlcc.analysis.study_result import _stats

    stats = _stats(np.array([1.7e308, 1.7e308, 1.6e308]))
    assert stats["mean"] == pytest.approx(1.6666666666666667e308)
    assert np.isfinite(stats["std"]) and stats["max"] == 1.7e308


# -- issue 27, item 6: the small ones ------------------------------------------------------------
@pytest.mark.parametrize("pose", ["--", "", ",", "1", "1,2,3", "1,x", "1,nan", "1,inf",
                                  "1,1e300", " , ", "1;2", "0x1,2", "4,0"])
def test_inspect_refuses_a_malformed_pose_in_one_line(pose, capsys):
    """Every malformed --pose (argparse's "--" included, which reached .split as a list) is
    one line naming --pose, the value and the expected form."""
    err = refused(capsys, ["inspect", "twolink", f"--pose={pose}"], "--pose",
                  "2 joint angles (rad)", "e.g. --pose=0,0")
    assert repr(pose) in err


def test_inspect_accepts_a_pose_within_the_joint_limits(capsys):
    assert main(["inspect", "twolink", "--pose=-3.14,0.5"]) == 0
    assert "at the pose q = [-3.14  0.5 ] rad" in capsys.readouterr().out


# every law parameter with a value far beyond its bound, the field as the file names it
HUGE_LAW_PARAMETERS = [
    ({"controller.natural_frequency": 1e154}, "controller.natural_frequency", "rad/s"),
    ({"controller.damping_ratio": 1e6}, "controller.damping_ratio", "at most"),
    ({"controller.natural_frequency": None, "controller.kp": 1e300, "controller.kd": 30.0},
     "controller.kp", "1/s^2"),
    ({"controller.natural_frequency": None, "controller.kp": 225.0, "controller.kd": 1e300},
     "controller.kd", "1/s"),
    ({"controller.nominal_payload_kg": 1e308, "controller.model_payload": "nominal"},
     "controller.nominal_payload_kg", "kg"),
    ({"controller.law": "pid-fl", "controller.pid-fl.integral_pole": 1e200},
     "controller.pid-fl.integral_pole", "rad/s"),
    ({"controller.law": "pid-fl", "controller.pid-fl.ki": 1e300}, "controller.pid-fl.ki",
     "1/s^3"),
    ({"controller.law": "sliding-mode", "controller.sliding-mode.switching_gain": 1e308},
     "controller.sliding-mode.switching_gain", "N m"),
    ({"controller.law": "sliding-mode", "controller.sliding-mode.lambda": 1e308},
     "controller.sliding-mode.lambda", "1/s"),
    ({"controller.law": "sliding-mode", "controller.sliding-mode.boundary_layer": 1e308},
     "controller.sliding-mode.boundary_layer", "rad/s"),
    ({"controller.law": "adaptive", "controller.adaptive.initial_mass_kg": 1e308},
     "controller.adaptive.initial_mass_kg", "kg"),
    ({"controller.law": "adaptive", "controller.adaptive.adaptation_gain": 1e308},
     "controller.adaptive.adaptation_gain", "kg^2/J"),
    ({"controller.law": "adaptive", "controller.adaptive.damping": 1e308},
     "controller.adaptive.damping", "N m s/rad"),
    ({"controller.law": "adaptive", "controller.adaptive.lambda": [1e308, 1.0]},
     "controller.adaptive.lambda", "1/s"),
    ({"tradeoff.natural_frequency": [5.0, 1e154]}, "tradeoff.natural_frequency", "rad/s"),
]


@pytest.mark.parametrize(("overrides", "field", "unit"), HUGE_LAW_PARAMETERS)
def test_every_law_parameter_has_a_stated_upper_bound(overrides, field, unit):
    """1e308 switching gains and masses ran to a 300-digit torque ratio with exit 0: every
    law parameter is bounded, the bound and its unit in the message."""
    with pytest.raises(InputError) as caught:
        load_scenario("twolink-ptp", overrides)
    assert caught.value.field == field
    assert "must be at most" in caught.value.rule and unit in caught.value.rule


def test_a_huge_switching_gain_is_refused_before_any_run(tmp_path, capsys):
    refused(capsys, ["simulate", "twolink-ptp", "--no-plots", "--out", str(tmp_path / "o"),
                     "--set", "controller.law=sliding-mode",
                     "--set", "controller.sliding-mode.switching_gain=1e308"],
            "controller.sliding-mode.switching_gain", "must be at most", "N m")
    assert not (tmp_path / "o").exists()


def test_the_pid_fl_check_runs_only_under_pid_fl():
    """Ki beyond the Hurwitz bound is the pid-fl law's concern only: under fl the file
    loads; under pid-fl it is refused naming the key as written in the file."""
    table = {"controller.pid-fl.ki": 1e9}
    assert load_scenario("twolink-ptp", table).controller.law == "fl"
    with pytest.raises(InputError) as caught:
        load_scenario("twolink-ptp", {**table, "controller.law": "pid-fl"})
    assert caught.value.field == "controller.pid-fl.ki" and "Hurwitz" in caught.value.rule


def test_large_gains_under_fl_name_the_gain_not_a_pid_key():
    """natural_frequency = 1e154 under fl was refused as 'controller.pid-fl.integral_pole',
    a key not in the file: it is the gain itself that is refused."""
    with pytest.raises(InputError) as caught:
        load_scenario("twolink-ptp", {"controller.natural_frequency": 1e154})
    assert caught.value.field == "controller.natural_frequency"
    assert "pid" not in str(caught.value)


def test_diverged_run_says_how_far_it_got_of_what(tmp_path, strong_seed6r, capsys):
    """A runaway sampled loop (motors that never saturate, a 0.2 s control period): the
    message says it diverged, when, which joint at what speed, and how much of the motion and
    the hold was simulated (it said 'the whole 4.5 s motion and 0.5 s held after it')."""
    robot = strong_seed6r(tmp_path)
    scenario = tmp_path / "runaway.toml"
    text = (Path(resolve_robot_path("seed6r")).parent.parent / "scenarios"
            / "paper-ptp.toml").read_text()
    scenario.write_text(text.replace('robot = "seed6r"', f'robot = "{robot.name}"\n'
                                     "hold_after_s = 0.5")
                        .replace("control_period = 0.001", "control_period = 0.2"))
    assert main(["simulate", str(scenario), "--no-plots", "--out", str(tmp_path / "o")]) == 3
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if "simulated" in line)
    assert "the whole" not in out
    assert line.strip().startswith("diverged at t = "), line
    assert "rad/s" in line and "(joint " in line, line
    assert line.endswith("of the 4.5 s motion and the 0.5 s hold"), line
    at = float(line.split("diverged at t = ")[1].split(" s")[0])
    simulated = float(line.split(": simulated ")[1].split(" s of")[0])
    assert 0 < simulated < at < 4.5, line  # the last kept sample, before the runaway step


def test_the_tip_refusal_names_tip(capsys, tmp_path):
    """A tip with no moving joint before it was refused naming locked_joints."""
    with pytest.raises(InputError) as caught:
        load_scenario("ur5-pick", {"robot.tip": "base_link"})
    assert caught.value.field == "tip" and caught.value.value == "base_link"
    assert "no joint moves" in caught.value.rule and "e.g." in caught.value.rule


def test_a_study_path_removed_from_the_schema_is_refused_at_load(tmp_path, capsys):
    """A linked path `duration` (gone from the schema): every point was invalid and the
    study exited 0 with '4 of 4 points (4 invalid)'; now exit 2 at load, before any point."""
    body = GRID.format(scenario="twolink-ptp").replace(
        'path = "payload_kg"', 'path = ["trajectory.duration", "duration"]'
    ).replace("values = [0.0, 0.1]", "values = [1.5, 2.0, 2.5, 3.0]")
    path = study_file(tmp_path, body)
    refused(capsys, ["study", str(path), "--out", str(tmp_path / "o")], "duration", str(path))
    assert not (tmp_path / "o").exists()


def test_a_study_whose_every_point_is_invalid_is_refused_at_load(tmp_path, capsys):
    """Every point refused by the scenario loader (negative payloads): nothing to compute,
    so the study file is refused (exit 2) naming the first point's reason."""
    body = GRID.format(scenario="twolink-ptp").replace("values = [0.0, 0.1]",
                                                       "values = [-1.0, -2.0]")
    path = study_file(tmp_path, body)
    refused(capsys, ["study", str(path), "--out", str(tmp_path / "o")], str(path),
            "every one of its 2 points", "payload_kg", ">= 0")
    assert not (tmp_path / "o").exists()


def test_a_study_with_some_invalid_points_still_runs(tmp_path, capsys):
    body = GRID.format(scenario="twolink-ptp").replace("values = [0.0, 0.1]",
                                                       "values = [-1.0, 0.1]")
    assert main(["study", str(study_file(tmp_path, body)), "--no-plots",
                 "--out", str(tmp_path / "o")]) == 0
    assert "2 of 2 points (1 ok, 1 invalid)" in capsys.readouterr().out


@pytest.mark.parametrize(("old", "new", "field", "rule"), [
    ("d = 0.0", "d = 1e154", "links[0].d", "at most 100 m"),
    ("a = 1.0", "a = -1e3", "links[0].a", "at most 100 m"),
    ("com = [-0.5, 0.0, 0.0]", "com = [-0.5, 0.0, 1e200]", "links[0].com", "at most 100 m"),
    ("translation = [0.0, 0.0, 0.0]", "translation = [1e154, 0.0, 0.0]", "tool.translation",
     "at most 100 m"),
    ("mass = 1.0", "mass = 1e300", "links[0].mass", "at most 100000 kg"),
])
def test_export_mjcf_refuses_lengths_and_masses_beyond_a_physical_bound(old, new, field, rule,
                                                                        tmp_path, capsys):
    """A link length d = 1e154 was written into an MJCF model: the robot loader refuses
    lengths beyond 100 m and masses beyond 100 t, naming the field (export-mjcf loads the
    robot through it, as every command does)."""
    text = Path(resolve_robot_path("twolink")).read_text()
    assert old in text
    robot = tmp_path / "huge.toml"
    robot.write_text(text.replace(old, new, 1))
    refused(capsys, ["export-mjcf", str(robot), str(tmp_path / "arm.xml")], field,
            rule)
    assert not (tmp_path / "arm.xml").exists()


@pytest.mark.parametrize("motors", ["", "  "])
def test_an_empty_motors_path_in_the_robot_table_is_refused_naming_it(motors):
    """`motors = ''` in a scenario's [robot] table was taken as the scenario's own folder
    ("...scenarios: is a directory"), naming no field: it is refused as robot.motors."""
    table = {"name": str(DATA / "twolink.urdf"), "tip": "link2", "motors": motors}
    with pytest.raises(InputError, match=r"robot\.motors.*must name a motors file"):
        load_scenario("twolink-ptp", {"robot": table})


@pytest.mark.parametrize("key", ["stall_torque", "no_load_speed"])
def test_a_motor_value_beyond_its_bound_is_refused(key, tmp_path, capsys):
    """`--set robot.motors.stall_torque[1]=1.8e308` overflowed Us - (Us / ws) w (a
    RuntimeWarning the fuzz suite found): motor values have an upper bound, named."""
    refused(capsys, ["simulate", "twolink-ptp", "--set", f"robot.motors.{key}[1]=1e300",
                     "--no-plots", "--out", str(tmp_path / "o")], f"motors.{key}", "at most 1e+12")


@pytest.mark.parametrize(("law", "key", "rule"), [
    ("sliding-mode", "sliding-mode.boundary_layer", "at least 1e-06 rad/s"),
    ("adaptive", "adaptive.damping", "at least 1e-09 N m s/rad"),
    ("lqr", "lqr.r", "at least 1e-24"),
])
def test_a_subnormal_law_divisor_is_refused(law, key, rule, tmp_path, capsys):
    """A boundary layer, a damping or an input weight of 1e-320 passed "> 0" and overflowed
    the division (RuntimeWarning; found by the fuzz suite in a clean-clone CI run): each
    divisor has a stated least value."""
    refused(capsys, ["simulate", "twolink-ptp", "--set", f"controller.law={law}", "--set",
                     f"controller.{key}=1e-320", "--no-plots", "--out", str(tmp_path / "o")],
            f"controller.{key}", rule)


def test_a_reader_that_leaves_ends_the_command_quietly():
    """`dlcc robots | head -1`: the reader closes the pipe before dlcc has written; dlcc stops
    with SIGPIPE's shell status (141) and says nothing (it said "dlcc: error: [Errno 32]
    Broken pipe")."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first line
    try:
        done = subprocess.run([sys.executable, "-m", "dlcc.cli", "robots"], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write)
    assert done.returncode == 141 and done.stderr == ""
