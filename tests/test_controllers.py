"""The DLCC by controller (dlcc.analysis.controllers, `dlcc controllers`)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from dlcc.analysis.capacity_search import capacity
from dlcc.analysis.controllers import ControllersResult, controllers, law_controller
from dlcc.cli import EXIT_BAD_INPUT, main
from dlcc.control.laws import LAWS
from dlcc.errors import InputError
from dlcc.simulation.scenario import load_scenario


@pytest.fixture(scope="module")
def hold_scenario():
    """twolink-ptp at a coarse resolution: cheap enough for every law."""
    scenario = load_scenario("twolink-ptp")
    return dataclasses.replace(scenario, capacity=dataclasses.replace(
        scenario.capacity, resolution_kg=0.01))


@pytest.fixture(scope="module")
def compared(hold_scenario):
    return controllers(hold_scenario)


def test_each_law_gets_the_capacity_its_own_search_finds(hold_scenario, compared):
    """Every row equals a plain DLCC search of the scenario with that law set in it."""
    assert compared.laws == tuple(LAWS)  # every law of the registry, in its order
    for law in ("fl", "pid-fl"):
        alone = capacity(dataclasses.replace(hold_scenario,
                                             controller=law_controller(hold_scenario, law)))
        assert compared.capacity_of(law).as_dict() == alone.as_dict()


def test_integral_action_carries_more_than_plain_fl(compared):
    """FL's DLCC on twolink-ptp is set by the unknown load's steady error; PID-FL removes it."""
    fl, pid = compared.capacity_of("fl"), compared.capacity_of("pid-fl")
    assert fl.limited_by == ("error",)
    assert pid.dlcc_kg > fl.dlcc_kg
    assert compared.best in compared.laws
    assert compared.capacity_of(compared.best).dlcc_kg == max(
        c.dlcc_kg for c in compared.capacities)


def test_the_result_saves_and_loads_back_equal(compared, tmp_path):
    compared.save(tmp_path / "out")
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {
        "controllers.json", "controllers.csv", "controllers.png"}
    assert ControllersResult.load(tmp_path / "out") == compared
    lines = (tmp_path / "out" / "controllers.csv").read_text().splitlines()
    assert lines[0].startswith("law,dlcc_kg,limited_by") and len(lines) == len(LAWS) + 1


def test_adaptive_runs_with_a_payload_free_model():
    scenario = load_scenario("seed6r-hold")
    assert scenario.controller.model_payload == "true"
    assert law_controller(scenario, "adaptive").model_payload == "none"
    assert law_controller(scenario, "pid-fl").model_payload == "true"


def test_unknown_laws_are_refused(hold_scenario):
    with pytest.raises(InputError, match="must be one of"):
        controllers(hold_scenario, ["fl", "mpc"])
    with pytest.raises(InputError, match="distinct"):
        controllers(hold_scenario, ["fl", "fl"])


def test_cli_prints_the_table_and_writes_the_folder(tmp_path, capsys):
    out = tmp_path / "laws"
    assert main(["controllers", "twolink-ptp", "--laws", "fl,pid-fl", "--out", str(out),
                 "--set", "capacity.resolution_kg=0.01"]) == 0
    printed = capsys.readouterr().out
    assert "fl " in printed and "pid-fl" in printed and "largest DLCC" in printed
    data = json.loads((out / "controllers.json").read_text())
    assert data["laws"] == ["fl", "pid-fl"] and data["overrides"] == {
        "capacity.resolution_kg": 0.01}


@pytest.mark.parametrize("arguments, words", [
    (["--laws", "fl,mpc"], "'--laws' = 'mpc'"),
    (["--set", "controller.law=mpc"], "controller.law"),
    (["--set", "controller.adaptive.adaptation_gain=-1"], "adaptation_gain"),
])
def test_cli_bad_input_exits_2_with_one_line(arguments, words, tmp_path, capsys):
    assert (main(["controllers", "twolink-ptp", "--out", str(tmp_path / "x"), *arguments])
            == EXIT_BAD_INPUT)
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_optimal_bound_is_named_for_exact_tracking(compared):
    """The optimal-control DLCC is a bound only for motions that end held at rest at the exact
    end poses: the table's line says so and that a law may exceed it, never "upper bound"."""
    text = dataclasses.replace(compared, optimal_bound_kg=1.0).describe()
    line = next(row for row in text.splitlines() if "optimal" in row)
    assert "optimal bound for exact tracking" in line and "upper" not in text
    assert "a law may exceed it by using the error allowance" in text
    assert max(map(len, text.splitlines())) <= 100  # wrapped as the terminal shows it


def test_a_law_exceeds_the_exact_tracking_bound_by_using_the_error_allowance():
    """paper-ptp's optimal-control bound is the holding capacity at its start pose (6.668 kg,
    joint 2): the optimal problem holds the payload at rest at the exact end poses, where
    |g| <= Us. pid-fl at dlcc tune's best (wn 2.292 rad/s, zeta 0.974, p 204 rad/s) carries
    6.952 kg: its arm never holds the payload at the start pose but sags, within the 10 mm
    bound, and joint 2, moving against its own torque, commands more than its stall torque,
    which the speed-dependent bound (Eqs. 22-23) allows only in that braking direction."""
    import numpy as np

    from dlcc.analysis.optimal import holding_capacity
    from dlcc.simulation.runner import prepare, simulate

    held = holding_capacity(prepare("paper-ptp"), prepare("paper-ptp").reference.q[0])
    assert held.joint == 2 and held.payload_kg == pytest.approx(6.668, abs=5e-4)
    run = simulate(load_scenario("paper-ptp", {
        "controller.law": "pid-fl", "controller.natural_frequency": 2.292,
        "controller.damping_ratio": 0.974, "controller.pid-fl.integral_pole": 204.0,
        "payload_kg": 6.952}))
    assert run.within_error_bound and run.within_torque_bound
    stall = prepare("paper-ptp").limits.stall_torque[1]
    beyond = np.abs(run.tau_command[:, 1]) > stall
    assert beyond.any() and np.abs(run.tau_command[:, 1]).max() > 1.02 * stall
    # every sample beyond the stall torque brakes: the joint moves against its torque
    assert np.all(run.tau_command[beyond, 1] * run.qd[beyond, 1] < 0)
    assert 0.005 < run.tracking_error.max() <= 0.010  # it sags, inside the error bound
