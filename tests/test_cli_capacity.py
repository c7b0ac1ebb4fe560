"""The capacity and tradeoff commands (issue #4): output files, input errors, interruption."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import subprocess
import sys
from importlib import resources

import matplotlib.image as mpimg
import pytest
from stage_hook import STAGE_CAP_S

import dlcc.analysis.capacity_search as capacity_module
from dlcc.analysis.evaluation import Evaluation
from dlcc.cli import main
from dlcc.outcomes import RunStatus
from dlcc.simulation.constraints import Check

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EVALUATION_KEYS = {"payload_kg", "max_error_m", "max_torque_ratio", "saturated", "status"}


def bundled_text(name: str) -> str:
    return (resources.files("dlcc.scenarios") / f"{name}.toml").read_text()


def edited(text: str, *changes: tuple[str, str]) -> str:
    for old, new in changes:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def ptp_coarse(tmp_path_factory):
    """paper-ptp with a 20 g resolution and a 1 kg ceiling."""
    path = tmp_path_factory.mktemp("scenario") / "ptp-coarse.toml"
    path.write_text(edited(bundled_text("paper-ptp"),
                           ("resolution_kg = 0.001", "resolution_kg = 0.02"),
                           ("ceiling_kg = 5.0", "ceiling_kg = 1.0")))
    return path


@pytest.fixture(scope="module")
def circle_grid(tmp_path_factory):
    """paper-circle-torque's first 0.5 s of arc (turns = 0.5 s / period) with a 2 x 1 gain grid
    (no DLCC searches)."""
    path = tmp_path_factory.mktemp("scenario") / "circle-grid.toml"
    path.write_text(edited(bundled_text("paper-circle-torque"),
                           ("period = 6.283185307179586\n",
                            "period = 6.283185307179586\nturns = 0.07957747154594767\n"))
                    + "\n[tradeoff]\nnatural_frequency = [8.0, 16.0]\ndamping_ratio = [1.0]\n"
                    "capacity = false\n")
    return path


@pytest.fixture(scope="module")
def capacity_run(ptp_coarse, tmp_path_factory):
    out = tmp_path_factory.mktemp("capacity-out")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(["capacity", str(ptp_coarse), "--out", str(out)])
    return status, out, printed.getvalue()


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    image = mpimg.imread(path)
    assert image.shape[0] > 100 and image.shape[1] > 100


def test_capacity_command_writes_json_and_figure(capacity_run):
    status, out, _ = capacity_run
    assert status == 0
    data = json.loads((out / "capacity.json").read_text())
    for key in ("dlcc_kg", "limited_by", "capacity_error_kg", "capacity_torque_kg",
                "error_bound_m", "resolution_kg", "evaluations"):
        assert key in data
    assert data["resolution_kg"] == 0.02 and data["error_bound_m"] == 0.010
    assert data["status"] == "found" and data["limited_by"] == ["error"]
    assert data["dlcc_kg"] == min(data["capacity_error_kg"], data["capacity_torque_kg"])
    assert data["capacity_torque_status"] == "above-ceiling"
    assert data["evaluations"]
    for row in data["evaluations"]:
        assert EVALUATION_KEYS <= set(row)
    by_payload = {row["payload_kg"]: row for row in data["evaluations"]}
    at = by_payload[data["dlcc_kg"]]
    above = by_payload[round(data["dlcc_kg"] + 0.02, 12)]
    assert at["max_error_m"] <= data["error_bound_m"] < above["max_error_m"]
    assert_png(out / "capacity.png")


def test_capacity_command_prints_the_result(capacity_run):
    status, out, printed = capacity_run
    data = json.loads((out / "capacity.json").read_text())
    assert f"DLCC = {data['dlcc_kg']:.3f} kg, limited by the error bound" in printed
    assert f"{len(data['evaluations'])} simulations" in printed


def test_tradeoff_command_writes_json_csv_and_figure(circle_grid, tmp_path, capsys):
    assert main(["tradeoff", str(circle_grid), "--out", str(tmp_path)]) == 0
    assert "2 gain points" in capsys.readouterr().out
    data = json.loads((tmp_path / "tradeoff.json").read_text())
    assert data["interrupted"] is False and len(data["points"]) == 2
    assert [p["natural_frequency"] for p in data["points"]] == [8.0, 16.0]
    assert data["pareto_front"] and data["best_capacity"] is None
    with open(tmp_path / "tradeoff.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    assert {"natural_frequency_rad_s", "max_error_m", "max_torque_ratio", "pareto"} <= set(rows[0])
    for row, point in zip(rows, data["points"], strict=True):
        assert float(row["natural_frequency_rad_s"]) == point["natural_frequency"]
        assert float(row["max_error_m"]) == pytest.approx(point["max_error_m"], rel=1e-9)
        assert float(row["max_torque_ratio"]) == pytest.approx(point["max_torque_ratio"],
                                                               rel=1e-9)
        assert bool(float(row["pareto"])) == point["pareto"]
    assert_png(tmp_path / "tradeoff.png")


@pytest.mark.parametrize("command", ["capacity", "tradeoff"])
@pytest.mark.parametrize(("option", "value", "words"), [
    ("--workers", "0", "must be >= 1"),
    ("--workers", "-3", "must be >= 1"),
    ("--scheduler", "localhost:8786", "Dask scheduler address"),
    ("--scheduler", "tcp://", "Dask scheduler address"),
    ("--scheduler", "tcp://[::1", "Dask scheduler address"),
    ("--scheduler", "inproc://x", "Dask scheduler address"),
    ("--connect-timeout", "0", "must be > 0"),
    ("--connect-timeout", "ten", "plain decimal"),
])
def test_bad_executor_options_exit_2(command, option, value, words, tmp_path, capsys,
                                    monkeypatch):
    monkeypatch.delenv("DLCC_CONNECT_TIMEOUT_S", raising=False)  # --connect-timeout sets it
    status = main([command, "paper-ptp", option, value, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2
    assert option in err and words in err and "Traceback" not in err
    assert not (tmp_path / "capacity.json").exists()


def test_unreachable_scheduler_exits_2(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("DLCC_CONNECT_TIMEOUT_S", "5")  # restored after: --connect-timeout sets it
    status = main(["capacity", "paper-ptp", "--scheduler", "tcp://127.0.0.1:1",
                   "--connect-timeout", "2", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2 and "--scheduler" in err and "cannot connect" in err
    assert "Traceback" not in err


def test_unknown_scenario_exits_2(tmp_path, capsys):
    assert main(["capacity", "no-such-scenario", "--out", str(tmp_path)]) == 2
    assert "not a bundled scenario" in capsys.readouterr().err


def test_interrupted_capacity_keeps_finished_simulations(monkeypatch, ptp_coarse, tmp_path,
                                                         capsys):
    calls = []

    def fake_evaluate(scenario, gains, payload_kg, constraints=None):
        calls.append(payload_kg)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return Evaluation(payload_kg=payload_kg, max_error_m=0.001, max_error_time_s=1.0,
                          max_torque_ratio=0.5, max_torque_ratio_joint=2,
                          max_torque_ratio_time_s=0.5, worst_error_joint=2, saturated=False,
                          status=RunStatus.OK,
                          checks=(("error", Check(0.001, True, 2, 1.0)),
                                  ("torque", Check(0.5, True, 2, 0.5))))

    monkeypatch.setattr(capacity_module, "evaluate", fake_evaluate)
    assert main(["capacity", str(ptp_coarse), "--out", str(tmp_path)]) == 130
    assert "interrupted after 3 simulations" in capsys.readouterr().out
    data = json.loads((tmp_path / "capacity.json").read_text())
    assert data["status"] == "interrupted" and data["dlcc_kg"] is None
    assert [row["payload_kg"] for row in data["evaluations"]] == [0.1, 0.2, 0.3]
    assert_png(tmp_path / "capacity.png")


def test_error_failure_names_the_joint_with_the_largest_angle_error(capacity_run):
    _, out, printed = capacity_run
    data = json.loads((out / "capacity.json").read_text())
    failing = next(row for row in data["evaluations"]
                   if row["payload_kg"] == data["binding_payload_kg"])
    assert not failing["passes_error"]
    assert (f"fails at {data['binding_payload_kg']:g} kg at t = {data['binding_time_s']:.3f} s, "
            f"largest joint-angle error on joint {failing['worst_error_joint']}") in printed


def test_capacity_overrides_apply_and_are_recorded(ptp_coarse, tmp_path, capsys):
    status = main(["capacity", str(ptp_coarse), "--set", "capacity.ceiling_kg=0.1",
                   "--set", "capacity.start_kg=0.1", "--out", str(tmp_path)])
    assert status == 0
    data = json.loads((tmp_path / "capacity.json").read_text())
    assert data["overrides"] == {"capacity.ceiling_kg": 0.1, "capacity.start_kg": 0.1}
    assert data["ceiling_kg"] == 0.1
    assert max(row["payload_kg"] for row in data["evaluations"]) <= 0.1


def test_tradeoff_overrides_are_recorded(circle_grid, tmp_path, capsys):
    assert main(["tradeoff", str(circle_grid), "--set", "tradeoff.natural_frequency=[8.0]",
                 "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "tradeoff.json").read_text())
    assert data["overrides"] == {"tradeoff.natural_frequency": [8.0]}
    assert [p["natural_frequency"] for p in data["points"]] == [8.0]
def test_interrupted_tradeoff_says_so_and_keeps_finished_points(monkeypatch, circle_grid,
                                                                tmp_path, capsys):
    import dlcc.analysis.tradeoff as tradeoff_module

    real = tradeoff_module.evaluate_gain_point
    calls = []

    def interrupted_second(scenario, with_capacity, gain_point):
        calls.append(gain_point)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(scenario, with_capacity, gain_point)

    monkeypatch.setattr(tradeoff_module, "evaluate_gain_point", interrupted_second)
    assert main(["tradeoff", str(circle_grid), "--out", str(tmp_path / "out")]) == 130
    printed = capsys.readouterr().out
    assert "interrupted after 1 of 2 gain points" in printed
    assert "largest DLCC" not in printed  # capacity = false: no DLCC was searched
    data = json.loads((tmp_path / "out" / "tradeoff.json").read_text())
    assert data["interrupted"] is True and len(data["points"]) == 1


def test_demo_prints_the_ik_table_and_the_dlcc(tmp_path, capsys):
    """`make demo` runs `dlcc demo`: the paper's IK table, then the DLCC of paper-ptp."""
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    printed = capsys.readouterr().out
    assert "P_i paper" in printed and "P_f paper" in printed
    data = json.loads((tmp_path / "demo" / "capacity.json").read_text())
    assert data["scenario"] == "paper-ptp" and data["status"] == "found"
    binds = " and ".join(data["limited_by"])
    assert f"DLCC = {data['dlcc_kg']:.3f} kg, limited by the {binds} bound" in printed


# twolink held at its goal for 0.05 s: a whole (short) motion for the searches
HOLD_SET = ["--set", "hold_after_s=0", "--set",
            'trajectory={ type = "hold", duration = 0.05, at = { q = [0.6, 0.9] } }']


def test_motor_sizing_prints_a_table_with_a_row_per_joint(tmp_path, capsys):
    from dlcc.analysis.sizing import MotorSizing

    assert main(["motor-sizing", "twolink-ptp", "--target-kg", "3", *HOLD_SET,
                 "--set", "controller.model_payload=true", "--no-plots",
                 "--out", str(tmp_path / "sizing")]) == 0
    lines = capsys.readouterr().out.splitlines()
    sizing = MotorSizing.load(tmp_path / "sizing")
    header = next(i for i, line in enumerate(lines) if line.split()[:1] == ["joint"])
    rows = [lines[header + 1].split(), lines[header + 2].split()]
    assert [row[0] for row in rows] == ["1", "2"]  # joints from 1
    for row, physical in zip(rows, sizing.physical.required, strict=True):
        assert f"{physical:.3f}" in row
    assert max(map(len, lines[:-1])) <= 120  # a table, not a 900-character line


def test_a_partial_run_is_refused_by_the_capacity_command(tmp_path, capsys):
    assert main(["capacity", "twolink-ptp", "--set", "until_s=1", "--no-plots",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "until_s" in err and "capacity search" in err and "2 s" in err
    assert not (tmp_path / "out").exists()


def test_a_capacity_study_on_a_partial_run_is_refused_at_load(tmp_path, capsys):
    study = tmp_path / "partial.toml"
    study.write_text('name = "partial"\nscenario = "twolink-ptp"\ntype = "grid"\n'
                     '[set]\nuntil_s = 1.0\n'
                     '[[parameters]]\npath = "payload_kg"\nvalues = [0.0, 0.1]\n')
    assert main(["study", str(study), "--no-plots", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "until_s = 1 s" in err and "whole motion" in err and str(study) in err
    # a study of simulations may stop early: it reports what it simulated
    study.write_text(study.read_text().replace('type = "grid"\n',
                                               'type = "grid"\ncompute = "simulation"\n'))
    assert main(["study", str(study), "--no-plots", "--out", str(tmp_path / "out")]) == 0


def test_the_readme_shows_what_the_demo_prints(tmp_path, monkeypatch, capsys):
    """Every line of the README's "What `make demo` prints" block is a line `dlcc demo`
    prints (run where `make demo` runs it: its default output folder); a line ending in "..."
    is the start of one."""
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme.split("## What `make demo` prints", 1)[1]
    block = section.split("```\n", 2)[1]
    monkeypatch.chdir(tmp_path)
    assert main(["demo"]) == 0
    printed = capsys.readouterr().out.splitlines()
    for line in block.splitlines():
        if line.endswith("..."):
            assert any(p.startswith(line[:-3]) for p in printed), line
        else:
            assert line in printed, line


BLAS_PROBE = """import os, sys
from dlcc.cli import main
status = main(sys.argv[1:])
import numpy  # loaded by the command (its OpenBLAS started with the environment it saw)
print(os.environ.get("OPENBLAS_NUM_THREADS"), len(os.listdir("/proc/self/task")))
sys.exit(status)
"""


@pytest.mark.parametrize(("argv", "given", "threads"), [
    (["inspect", "twolink"], None, "1"),  # dlcc's own small matrices: one BLAS thread
    (["inspect", "twolink"], "2", "2"),  # the user's choice stands
    (["identify", "twolink", "no-such-log"], None, None),  # large least squares
])
def test_the_cli_runs_blas_on_one_thread_unless_told_or_identifying(argv, given, threads):
    """OpenBLAS's threads only cost CPU on dlcc's 6-12-row matrices (and oversubscribe the
    cores beside --workers): the CLI asks for one, so the process runs one thread; a user's
    OPENBLAS_NUM_THREADS stands, and identify keeps BLAS's own pool for its least squares."""
    env = {k: v for k, v in os.environ.items() if k not in
           ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    done = subprocess.run([sys.executable, "-c", BLAS_PROBE, *argv], env=env, text=True,
                          capture_output=True, timeout=STAGE_CAP_S)
    seen, tasks = done.stdout.splitlines()[-1].split()
    assert seen == str(threads)
    if threads == "1":
        assert tasks == "1"  # no pool threads started: the process is one thread
