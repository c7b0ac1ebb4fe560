"""`dlcc tune` (issue 29 item 4): a law's settings that maximise the DLCC inside the bounds
that keep the loop meaningful, on twolink-ptp with tiny budgets."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dlcc.analysis.capacity_search import capacity
from dlcc.analysis.tuning import (
    CHATTER_SHARE,
    POINTS,
    TuneResult,
    _joint_scales,
    overrides_of,
    tune,
    tuning_space,
)
from dlcc.cli import main
from dlcc.control.laws import LAWS, SlidingMode
from dlcc.simulation.runner import closed_loop_spec, prepare
from dlcc.simulation.scenario import load_scenario


def test_tuning_improves_on_the_default_and_its_snippet_carries_it(tmp_path):
    """A property of the optimiser, not a number: with six DLCC searches on twolink-ptp, fl's
    best is above its default settings' DLCC (0.045 kg at wn = 15 rad/s), and the settings it
    reports, set on the scenario, give that DLCC again."""
    result = tune("twolink-ptp", "fl", budget=6, executor="threads")
    assert len(result.points) == 6
    assert result.default_dlcc_kg is not None and result.dlcc_kg > result.default_dlcc_kg
    assert result.dlcc_kg == max(p.dlcc_kg for p in result.points)
    again = capacity(load_scenario("twolink-ptp", result.settings), executor="threads")
    assert again.dlcc_kg == result.dlcc_kg and again.limited_by == result.limited_by
    scenario = tmp_path / "tuned.toml"  # the snippet, pasted in place of [controller]
    text = Path(load_scenario("twolink-ptp").file).read_text()
    head, tail = text.split("[controller]")
    rest = tail[tail.index("\n["):]
    scenario.write_text(head + result.snippet + rest)
    assert capacity(scenario, executor="threads").dlcc_kg == result.dlcc_kg


def test_settings_outside_the_conditions_are_never_evaluated():
    """Every point evaluated lies inside the box: wn at most pi / (5 T) (T the control
    period), at most 0.2 rad / delay with a command delay; sliding mode's layer bandwidth
    K / (phi M^_jj) at most 1 / (2 T) on every joint (the chattering condition)."""
    slow = load_scenario("twolink-ptp", {"control_period": 0.01, "control_delay_samples": 5})
    ceiling = {d.name: d.high for d in tuning_space(slow, "pid-fl")}
    assert ceiling["natural_frequency"] == pytest.approx(min(math.pi / (5 * 0.01), 0.2 / 0.005))
    seen: list[dict] = []
    result = tune(slow, "pid-fl", budget=6, executor="threads", evaluated=seen.append)
    assert len(seen) == 6 == len(result.points)
    for parameters in seen:
        assert parameters["natural_frequency"] <= ceiling["natural_frequency"]
        assert 0.5 <= parameters["damping_ratio"] <= 2.0 and parameters["integral_pole"] > 0
    smc = load_scenario("twolink-ptp", {"control_period": 0.005})
    seen.clear()
    tune(smc, "sliding-mode", budget=5, executor="threads", evaluated=seen.append)
    prepared = prepare(smc)
    inertia = _joint_scales(smc)[1]  # 1 / max over the motion of M^-1's column sums
    inverse = np.linalg.inv(prepared.robot.mass_matrix(prepared.reference.q[0]))
    for parameters in seen:
        settings = overrides_of(smc, "sliding-mode", parameters)
        gain = np.array(settings["controller.sliding-mode.switching_gain"])
        layer = np.array(settings["controller.sliding-mode.boundary_layer"])
        assert np.all(gain / (layer * inertia) <= CHATTER_SHARE / 0.005 * (1 + 1e-5))
        assert np.all(gain <= 0.5 * prepared.limits.stall_torque * (1 + 1e-6))
        # so the law's own condition (the coupled layer ratio) holds: chattering-free
        assert SlidingMode.layer_ratio(gain, layer, inverse, 0.005) <= 0.5 * (1 + 1e-5)


def test_resume_continues_without_repeating_a_search(tmp_path):
    """An interrupted (here: budget-limited) tuning continues from its points file: only the
    missing DLCC searches run, and the result is the one an uninterrupted run gives."""
    out = tmp_path / "tune"
    first = tune("twolink-ptp", "pd-gravity", budget=4, out=out, executor="threads")
    lines = (out / POINTS).read_text().splitlines()
    assert len(lines) == 1 + 4 and json.loads(lines[0])["law"] == "pd-gravity"
    seen: list[dict] = []
    resumed = tune("twolink-ptp", "pd-gravity", budget=7, out=out, resume=True,
                   executor="threads", evaluated=seen.append)
    assert len(seen) == 3 and resumed.points[:4] == first.points
    whole = tune("twolink-ptp", "pd-gravity", budget=7, executor="threads")
    assert resumed.points == whole.points and resumed.dlcc_kg == whole.dlcc_kg


def test_a_resume_on_another_law_is_refused(tmp_path):
    out = tmp_path / "tune"
    tune("twolink-ptp", "fl", budget=2, out=out, executor="threads")
    with pytest.raises(Exception, match="another scenario, law or box"):
        tune("twolink-ptp", "pd-gravity", budget=2, out=out, resume=True, executor="threads")


def test_the_command_writes_tune_json_and_loads_back(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["tune", "twolink-ptp", "--law", "fl", "--budget", "3", "--out", str(out),
                 "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "best: DLCC" in text and "[controller]" in text and 'law = "fl"' in text
    record = json.loads((out / "tune.json").read_text())
    assert record["dlcc_kg"] > 0 and record["settings"]["controller.law"] == "fl"
    assert "natural_frequency = " in record["snippet"]
    loaded = TuneResult.load(out)
    assert loaded.dlcc_kg == record["dlcc_kg"] and len(loaded.points) == 3
    # --resume on the finished folder with a larger budget continues it
    assert main(["tune", "twolink-ptp", "--law", "fl", "--budget", "4", "--out", str(out),
                 "--no-plots", "--resume"]) == 0
    assert len(TuneResult.load(out).points) == 4


@pytest.mark.parametrize("argv, says", [
    (["--law", "nope"], "invalid choice"),
    (["--law", "fl", "--budget", "0"], "--budget"),
    (["--law", "fl", "--resume"], "holds no tuning to resume"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, says):
    out = tmp_path / "empty"
    with pytest.raises(SystemExit) if "nope" in argv else _no_raise():
        status = main(["tune", "twolink-ptp", *argv, "--out", str(out), "--no-plots"])
        assert status == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def test_an_unfinished_tuning_needs_resume(tmp_path, capsys):
    out = tmp_path / "t"
    tune("twolink-ptp", "fl", budget=2, out=out, executor="threads")  # points, no tune.json
    assert main(["tune", "twolink-ptp", "--law", "fl", "--budget", "2", "--out", str(out),
                 "--no-plots"]) == 2
    assert "add --resume" in capsys.readouterr().err


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_every_law_of_the_registry_is_tunable_by_its_own_declaration():
    """The box is the law plug-in's (its TUNING), with the scenario-derived bounds resolved
    once for all: the Riccati laws' wn shares fl's gain ceiling (pi / (5 T) here), their zeta
    starts at 1/sqrt 2 (Q's velocity weight >= 0)."""
    slow = load_scenario("twolink-ptp", {"control_period": 0.01})
    fl = {d.name: d for d in tuning_space(slow, "fl")}
    for name, law in LAWS.items():
        space = tuning_space(slow, name)
        assert [d.name for d in space] == [t.name for t in law.TUNING] != []
        for d in space:
            assert 0 < d.low < d.high and "{ceiling}" not in d.why
    for name in ("lqr", "sdre"):
        box = {d.name: d for d in tuning_space(slow, name)}
        assert box["natural_frequency"].high == fl["natural_frequency"].high == pytest.approx(
            math.pi / (5 * 0.01))
        assert box["damping_ratio"].low == pytest.approx(1 / math.sqrt(2))


@pytest.mark.parametrize("law", ["lqr", pytest.param("sdre", marks=pytest.mark.slow)])
def test_tuning_a_riccati_law_keeps_or_improves_its_default_inside_the_box(law):
    """Four DLCC searches on twolink-ptp: every point inside the box, the best at least the
    default weights' DLCC (the default is the first point), and the tuned point is the law at
    the weights the box states: Q = diag(wn^4, wn^2 (4 zeta^2 - 2)), R = diag(M^(q_0))^-2."""
    seen: list[dict] = []
    result = tune("twolink-ptp", law, budget=4, executor="threads", evaluated=seen.append)
    space = tuning_space(load_scenario("twolink-ptp"), law)
    assert len(seen) == 4 and seen[0] == {"natural_frequency": 15.0, "damping_ratio": 1.0}
    for parameters in seen:
        assert all(d.inside(parameters[d.name]) for d in space)
    assert result.default_dlcc_kg is not None and result.dlcc_kg >= result.default_dlcc_kg
    wn, zeta = result.parameters["natural_frequency"], result.parameters["damping_ratio"]
    tuned = prepare(load_scenario("twolink-ptp", result.settings))
    built = closed_loop_spec(tuned, 0.0, controller=replace(tuned.scenario.controller,
                                                            law="sdre")).law
    np.testing.assert_allclose(np.diag(built.state_weight),
                               [wn**4] * 2 + [wn**2 * (4 * zeta**2 - 2)] * 2, rtol=1e-12)
    inertia = np.diag(tuned.robot.mass_matrix(tuned.reference.q[0]))
    np.testing.assert_allclose(np.diag(built.input_weight), inertia**-2.0, rtol=1e-12)


def test_tune_lqr_runs_end_to_end(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["tune", "twolink-ptp", "--law", "lqr", "--budget", "2", "--out", str(out),
                 "--no-plots"]) == 0
    assert 'law = "lqr"' in capsys.readouterr().out
    record = json.loads((out / "tune.json").read_text())
    assert record["law"] == "lqr" and record["dlcc_kg"] >= record["default_dlcc_kg"]
    assert set(record["parameters"]) == {"natural_frequency", "damping_ratio"}


def test_a_bad_law_names_every_law_of_the_registry(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["tune", "twolink-ptp", "--law", "nope", "--out", str(tmp_path / "t")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert all(name in err.splitlines()[-1] for name in LAWS)


def test_a_riccati_weight_in_the_scenario_is_refused_before_tuning(tmp_path, capsys):
    """Its own q would override the weights the box sets through wn and zeta: one line."""
    code = main(["tune", "twolink-ptp", "--law", "sdre", "--budget", "2", "--out",
                 str(tmp_path / "t"), "--set", "controller.sdre.q=[1, 1, 1, 1]"])
    err = capsys.readouterr().err
    assert code == 2 and "controller.sdre.q" in err and "leave it out" in err
    assert err.count("\n") == 1 and not (tmp_path / "t" / POINTS).exists()


def test_controllers_tuned_compares_the_riccati_laws_too(tmp_path, capsys):
    """`--tuned --laws lqr` tunes it (it was refused while its weights had no box)."""
    code = main(["controllers", "twolink-ptp", "--tuned", "--laws", "lqr", "--budget", "2",
                 "--out", str(tmp_path / "out"), "--no-plots"])
    assert code == 0 and "lqr: default" in capsys.readouterr().out


# -- docs/laws.md's tuning table: each row recomputed (the page is the claim, dlcc the check) ---
TUNING_TABLE = "| scenario | law | default DLCC (binds) | tuned DLCC (binds) | tuned settings |"
# the table's short names of the tuned settings
SHORT_NAMES = {"wn": "natural_frequency", "zeta": "damping_ratio", "p": "integral_pole",
               "Lambda": "lambda", "K/Us": "switching_share", "b": "layer_bandwidth",
               "gamma": "adaptation_gain"}


def _tuning_rows() -> list[list[str]]:
    from test_readme_numbers import _table

    return _table("laws", TUNING_TABLE)


def _claim(cell: str) -> tuple[float, str, bool]:
    """(DLCC kg, what binds, saturates itself) of a cell "6.433 kg (torque)"."""
    import re

    found = re.fullmatch(r"([0-9.]+) kg \(([a-z ]+?)(, saturates itself)?\)", cell)
    assert found, cell
    return float(found.group(1)), found.group(2), bool(found.group(3))


def test_the_tuning_table_has_every_law_on_each_scenario():
    rows = _tuning_rows()
    for name in ("paper-ptp", "ur5-pick", "panda-reach"):
        assert [r[1].strip("`") for r in rows if r[0] == name] == list(LAWS)


@pytest.mark.slow
@pytest.mark.parametrize("row", _tuning_rows(), ids=lambda row: f"{row[0]}-{row[1].strip('`')}")
def test_a_tuning_table_row_is_what_the_searches_find(row):
    """The row's default DLCC (the law at the scenario's own settings) and its tuned DLCC (at
    the settings the row states, as dlcc tune reports them), what binds in each, whether the
    law saturates itself, and the share of the optimal bound the page states for the scenario."""
    from dlcc.analysis.capacity_search import capacity

    name, law = row[0], row[1].strip("`")
    base = {"capacity.ceiling_kg": 20} if name == "paper-ptp" else {}
    scenario = load_scenario(name, base)
    parameters = {SHORT_NAMES[key]: float(value) for key, value in
                  (part.rsplit(" ", 1) for part in row[4].split(", "))}
    for cell, overrides in ((row[2], overrides_of(scenario, law, {})),
                            (row[3], overrides_of(scenario, law, parameters))):
        dlcc_kg, binds, saturates = _claim(cell)
        found = capacity(load_scenario(name, {**base, **overrides}), executor="threads")
        assert found.dlcc_kg == pytest.approx(dlcc_kg, abs=5e-4), cell
        assert " and ".join(found.limited_by) == binds and found.self_saturated == saturates
    assert row[5] == f"{100 * dlcc_kg / _stated_bounds()[name]:.0f} %"


def _stated_bounds() -> dict[str, float]:
    """The optimal bound docs/laws.md states for each scenario of its tuning table (kg)."""
    import re

    page = " ".join(Path(__file__).resolve().parents[1].joinpath("docs", "laws.md")
                    .read_text().split())
    found = re.search(r"the bound is `dlcc optimal-capacity` \(paper-ptp ([0-9.]+) kg, "
                      r"ur5-pick ([0-9.]+) kg, panda-reach ([0-9.]+) kg", page)
    return dict(zip(("paper-ptp", "ur5-pick", "panda-reach"), map(float, found.groups()),
                    strict=True))


def test_the_stated_bounds_are_the_holding_capacities_at_the_end_poses():
    """On the table's three scenarios the optimal bound is what the motors hold at rest at one
    end pose (dlcc optimal-capacity's optimum there, docs/optimal.md): the page's numbers."""
    from dlcc.analysis.optimal import holding_capacity

    for name, bound in _stated_bounds().items():
        prepared = prepare(name)
        held = min(holding_capacity(prepared, prepared.reference.q[i]).payload_kg
                   for i in (0, -1))
        assert held == pytest.approx(bound, abs=5e-3 if bound >= 10 else 5e-4), name
