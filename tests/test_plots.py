"""Figures: what a reader needs is on them (equal axes, ends marked, bounds, clipping, labels)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from dlcc import plots
from dlcc.analysis.tradeoff import TradeoffPoint, TradeoffResult
from dlcc.simulation.runner import simulate
from dlcc.simulation.scenario import load_scenario


@pytest.fixture(scope="module")
def circle_runs():
    """0.4 s of both circle cases at 0.3 kg: the accuracy case clips joint 2 at the start."""
    return [simulate(load_scenario(name, {"until_s": 0.4}))
            for name in ("paper-circle-torque", "paper-circle-accuracy")]


@pytest.fixture
def closing():
    figures = []
    yield figures.append
    for figure in figures:
        plots.close(figure)


def test_path_3d_has_equal_axes_marked_ends_and_payload(circle_runs, closing):
    figure = plots.path_3d(circle_runs[1])
    closing(figure)
    ax = figure.axes[0]
    spans = [np.diff(getattr(ax, f"get_{a}lim")())[0] for a in "xyz"]
    np.testing.assert_allclose(spans, spans[0], rtol=1e-12)
    np.testing.assert_allclose(ax.get_box_aspect(), ax.get_box_aspect()[0], rtol=1e-12)
    labels = ax.get_legend_handles_labels()[1]
    assert "start" in labels and "target" in labels
    assert "0.3 kg" in ax.get_title()


def test_overlaid_path_has_one_line_per_run_and_one_reference(circle_runs, closing):
    figure = plots.path_3d(circle_runs)
    closing(figure)
    labels = figure.axes[0].get_legend_handles_labels()[1]
    assert labels.count("desired") == 1  # both runs follow the same circle
    assert plots.run_labels(circle_runs)[0] in labels and plots.run_labels(circle_runs)[1] in labels


def share_of_available(tau: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """|tau| over the bound on its side, sample by sample (a loop, not the figure's code)."""
    share = np.empty_like(tau)
    for index, value in np.ndenumerate(tau):
        bound = tau_max[index] if value >= 0.0 else -tau_min[index]
        share[index] = abs(value) / bound
    return share


def test_torque_panels_are_the_share_of_the_available_torque(circle_runs, closing):
    accuracy = circle_runs[1]
    figure = plots.joint_torques(accuracy)
    closing(figure)
    commanded = share_of_available(accuracy.tau_command, accuracy.tau_min, accuracy.tau_max)
    applied = share_of_available(accuracy.tau_applied, accuracy.tau_min, accuracy.tau_max)
    clipped = (accuracy.tau_command > accuracy.tau_max) | (accuracy.tau_command < accuracy.tau_min)
    assert clipped[:, 1].any() and not clipped[:, 3].any()
    assert commanded[:, 1].max() > 1.0 > commanded[:, 3].max()
    panels = figure.axes[:6]
    for j, ax in enumerate(panels):
        lines = [line for line in ax.get_lines() if len(line.get_xdata()) == len(accuracy.t)]
        command_line, applied_line = lines[0], lines[1]
        peak = np.abs(np.asarray(command_line.get_ydata())).max()
        # the panel's largest use is max |U| / available, computed from the run's arrays,
        # and the one the metrics report (from the motor model at the joint speed)
        np.testing.assert_allclose(peak, commanded[:, j].max(), rtol=1e-12)
        np.testing.assert_allclose(peak, accuracy.metrics.max_torque_ratio_per_joint[j],
                                   rtol=1e-9)
        np.testing.assert_allclose(np.abs(applied_line.get_ydata()).max(), applied[:, j].max(),
                                   rtol=1e-12)
        assert applied[:, j].max() <= 1.0 + 1e-12  # the motor delivers at most its bound
        signs = np.sign(np.asarray(command_line.get_ydata()))
        np.testing.assert_array_equal(signs, np.sign(accuracy.tau_command[:, j]))
        bounds = sorted(line.get_ydata()[0] for line in ax.get_lines()
                        if line.get_linestyle() in (":", "-."))
        assert bounds == [-1.0, 1.0]
        low, high = ax.get_ylim()
        assert low < -1.0 and high > max(1.0, peak)
        assert ax.get_ylabel().startswith(f"joint {j + 1}:")
        assert f"{peak:.3g}" in " ".join(t.get_text() for t in ax.texts)
    # Joint 2's clipped samples are marked (x) and shaded; joint 4 has none.
    marks = [line for line in panels[1].get_lines() if line.get_marker() == "x"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == clipped[:, 1].sum()
    assert panels[1].collections and not panels[3].collections
    legend = figure.legends[0]
    assert {"commanded", "applied", "U_max(w): +1", "U_min(w): -1", "clipped (shaded)"} <= {
        t.get_text() for t in legend.get_texts()}


@pytest.mark.slow
def test_joint_labels_count_from_one_in_every_run_figure(circle_runs, closing):
    run = circle_runs[0]
    dof = run.q.shape[1]
    for make in (plots.joint_angles, plots.joint_torques):
        figure = make(run)
        closing(figure)
        labels = [ax.get_ylabel() for ax in figure.axes if ax.get_visible()]
        assert [label.split(":")[0] for label in labels] == [f"joint {j}"
                                                            for j in range(1, dof + 1)]
        assert not any("joint 0" in text for text in all_texts(figure))


def all_texts(figure) -> list[str]:
    """Every text a figure draws (titles, labels, tick labels, legends, annotations)."""
    figure.canvas.draw()
    return [t.get_text() for t in figure.findobj(lambda a: hasattr(a, "get_text")
                                                 and callable(a.get_text))]


def test_path_3d_colours_the_path_by_its_error(circle_runs, closing):
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    run = circle_runs[1]
    figure = plots.path_3d(run)
    closing(figure)
    ax = figure.axes[0]
    path, = [c for c in ax.collections if isinstance(c, Line3DCollection)]
    error_mm = 1e3 * np.linalg.norm(run.tool_position - run.tool_position_desired, axis=1)
    colours = np.asarray(path.get_array())
    assert len(colours) == len(run.t) - 1
    np.testing.assert_allclose(colours, np.maximum(error_mm[:-1], error_mm[1:]), rtol=1e-12)
    np.testing.assert_allclose(colours.max(), 1e3 * run.metrics.max_error_m, rtol=1e-9)
    bar = figure.axes[-1]  # the colour bar
    assert bar.get_ylabel() == "Cartesian error e(t) (mm)"
    labels = ax.get_legend_handles_labels()[1]
    assert f"max error {error_mm.max():.3g} mm at t = {run.t[np.argmax(error_mm)]:.2f} s" in labels
    assert any(label.startswith(f"error bound {1e3 * run.error_bound_m:g} mm") for label in labels)


def test_path_3d_shows_the_error_in_mm_and_the_target_above_the_max_error(circle_runs,
                                                                         closing):
    run = circle_runs[1]
    figure = plots.path_3d(run)
    closing(figure)
    ax = figure.axes[0]
    along = next(a for a in figure.axes if a.get_label() == "error along the path")
    error_mm = 1e3 * run.tracking_error
    line = along.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), run.t)
    np.testing.assert_allclose(line.get_ydata(), error_mm, rtol=1e-12)
    assert along.get_ylabel() == "e(t) (mm)"
    assert along.get_ylim()[1] >= max(error_mm.max(), 1e3 * run.error_bound_m)
    # drawn in zorder, not by depth: the target over the max-error marker, which is open
    target, = [c for c in ax.collections if c.get_gid() == "target"]
    worst, = [c for c in ax.collections if c.get_gid() == "max error"]
    assert not ax.computed_zorder and target.get_zorder() > worst.get_zorder()
    assert len(worst.get_facecolors()) == 0 or worst.get_facecolors()[0][3] == 0.0


def test_tracking_error_draws_into_a_given_axes(circle_runs, closing):
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2)
    closing(figure)
    assert plots.tracking_error(circle_runs[0], ax=right) is figure
    assert not left.lines and len(right.lines) >= 2


def texts_inside(figure) -> None:
    """Every legend and its texts lie inside the figure's area (nothing cut at the edge)."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    area = figure.bbox
    legends = figure.legends + [ax.get_legend() for ax in figure.axes if ax.get_legend()]
    assert legends
    for legend in legends:
        for artist in [legend, *legend.get_texts()]:
            box = artist.get_window_extent(renderer)
            assert (box.x0 >= area.x0 - 0.5 and box.x1 <= area.x1 + 0.5
                    and box.y0 >= area.y0 - 0.5 and box.y1 <= area.y1 + 0.5), (
                artist, box, area)


@pytest.fixture(scope="module")
def refused_threshold():
    """A threshold over the motion time on twolink-ptp whose shortest times are refused."""
    from dlcc.analysis.sizing import threshold

    return threshold("twolink-ptp", "trajectory.duration", 0.05, 3.0,
                     payload_kg=0.02, tolerance=0.2, scan=4)


def test_threshold_figure_has_units_and_whole_legends(refused_threshold, closing):
    result = refused_threshold
    refused = [p for p in result.evaluations if p.evaluation is None]
    assert refused and result.threshold is not None
    figure = plots.threshold_figure(result)
    closing(figure)
    texts_inside(figure)
    top, bottom = figure.axes[:2]
    assert bottom.get_xlabel() == "trajectory.duration (s)"
    legend = " ".join(t.get_text() for t in top.get_legend().get_texts())
    reason = refused[0].reason.rsplit(": ", 1)[-1]
    assert " ".join(reason.split()) in " ".join(legend.split())  # whole, only wrapped
    assert "..." not in legend
    labels = [t.get_text() for t in bottom.get_legend().get_texts()]
    assert f"threshold {result.threshold:.4g} s" in labels


def synthetic_capacity(error_kg=0.05, torque_kg=6.0, ceiling_kg=10.0, resolution_kg=0.01,
                       payloads=(0.1, 0.0, 0.05, 0.06, 5.0, 6.0, 6.01), diverged=()):
    """A capacity search (no simulation) whose 10 mm error bound binds at error_kg and whose
    torque bound at torque_kg: error and torque ratio linear in the payload, crossing their
    bounds half a resolution above the capacity; payloads in `diverged` diverged."""
    from dlcc.analysis.capacity_search import CapacityResult, ConstraintCapacity
    from dlcc.analysis.evaluation import Evaluation
    from dlcc.outcomes import RunStatus, SearchStatus
    from dlcc.simulation.constraints import Check

    def evaluation(m):
        error = 0.01 * (0.5 + 0.5 * m / (error_kg + 0.5 * resolution_kg))
        ratio = 0.5 + 0.5 * m / (torque_kg + 0.5 * resolution_kg)
        status = RunStatus.DIVERGED if m in diverged else RunStatus.OK
        ok = status == RunStatus.OK
        checks = (("error", Check(error, ok and error <= 0.01, 5, 4.5)),
                  ("torque", Check(ratio, ok and ratio <= 1.0, 2, 0.3)))
        return Evaluation(m, error, 4.5, ratio, 2, 0.3, 5, ratio > 1.0, status, checks)

    parts = tuple(ConstraintCapacity(name, kg, SearchStatus.FOUND,
                                     round(kg + resolution_kg, 9), joint, time_s)
                  for name, kg, joint, time_s in (("error", error_kg, 5, 4.5),
                                                  ("torque", torque_kg, 2, 0.3)))
    dlcc = min(error_kg, torque_kg)
    return CapacityResult(
        scenario="synthetic", dlcc_kg=dlcc,
        limited_by=tuple(p.constraint for p in parts if p.capacity_kg == dlcc),
        status=SearchStatus.FOUND, constraints=parts, error_bound_m=0.01,
        resolution_kg=resolution_kg, ceiling_kg=ceiling_kg, non_monotonic=False,
        non_monotonic_notes=[], evaluations=[evaluation(m) for m in payloads])


def panel_axes(figure, name: str) -> list:
    """The axes of a capacity figure's panel `name` ("error", "torque"): the main axes first,
    then the payload-0 stub left of a break, if any (the axes sharing its y axis)."""
    main = next(ax for ax in figure.axes if ax.get_label() == name)
    return [main] + [ax for ax in figure.axes if ax is not main
                     and ax.get_shared_y_axes().joined(ax, main)]


def evaluation_points(axes, gid: str = "evaluations") -> list[tuple[float, float]]:
    """The (payload, value) of every evaluation marker drawn on the axes."""
    points = []
    for ax in axes:
        for line in ax.get_lines():
            if line.get_gid() == gid:
                assert line.get_linestyle() == "None"  # markers only: no line between them
                points += list(zip(line.get_xdata(), line.get_ydata(), strict=True))
    return points


def test_capacity_figure_shows_both_capacities_decades_apart_and_what_binds(closing):
    result = synthetic_capacity()  # 0.05 kg under the error bound, 6 kg under the torque bound
    figure = plots.capacity_curve(result)
    closing(figure)
    for part in result.constraints:
        main, *stub = panel_axes(figure, part.constraint)
        assert main.get_xscale() == "log"  # 120 times apart: a log payload axis
        low, high = main.get_xlim()
        for other in result.constraints:  # every panel holds both capacities
            assert low < other.capacity_kg < other.first_failure_kg < high
        # one marker per evaluation, at its payload; payload 0 on the stub left of the break
        drawn = evaluation_points([main, *stub])
        assert sorted(x for x, _ in drawn) == sorted(e.payload_kg for e in result.evaluations)
        assert [x for x, _ in evaluation_points(stub)] == [0.0]
        legend = [t.get_text() for t in main.get_legend().get_texts()]
        where = ("largest joint-angle error on joint 5" if part.constraint == "error" else
                 "joint 2 beyond its bound")
        assert (f"capacity under the {part.constraint} bound {part.capacity_kg:.3f} kg "
                f"({part.first_failure_kg:.3f} kg fails at t = {part.time_s:.3f} s, {where})"
                in legend)
        # the bracket zoomed: the last passing and first failing payloads, the bound between
        zoom = next(ax for ax in figure.axes if ax.get_label() == f"{part.constraint} bracket")
        bracket = evaluation_points([zoom], "bracket")
        assert sorted(x for x, _ in bracket) == [part.capacity_kg, part.first_failure_kg]
        bound = 10.0 if part.constraint == "error" else 1.0
        values = sorted(y for _, y in bracket)
        assert values[0] < bound < values[1]
        assert zoom.get_ylim()[0] < values[0] and values[1] < zoom.get_ylim()[1]
    title = figure.get_suptitle()
    assert title.startswith("synthetic: DLCC = 0.050 kg, limited by the error bound "
                            "(largest joint-angle error on joint 5, t = 4.500 s at 0.060 kg)")
    assert "torque 6.000 kg" in title and "search ceiling 10 kg" in title
    plots.check_plottable(figure)


def test_capacity_figure_marks_diverged_runs_and_keeps_close_capacities_linear(closing):
    result = synthetic_capacity(error_kg=0.6, torque_kg=2.0, payloads=(0.1, 0.6, 0.61, 2.0,
                                                                        2.01, 3.0),
                                diverged=(3.0,))
    figure = plots.capacity_curve(result)
    closing(figure)
    error, = panel_axes(figure, "error")
    assert error.get_xscale() == "linear" and error.get_xlim()[0] == 0.0
    assert error.get_xlim()[1] >= 3.0  # the evaluation beyond both capacities is in view
    crosses = [line for line in error.get_lines() if line.get_gid() == "evaluations"
               and line.get_marker() == "X"]
    assert [list(line.get_xdata()) for line in crosses] == [[3.0]]
    assert crosses[0].get_label().startswith("diverged")
    assert "1 simulation(s) diverged" in figure.get_suptitle()
    assert len(evaluation_points([error])) == len(result.evaluations)


def test_capacity_figure_of_a_search_holds_every_evaluation(closing):
    from dlcc.analysis.capacity_search import capacity
    from dlcc.simulation.scenario import load_scenario

    result = capacity(load_scenario("twolink-ptp", {"capacity.resolution_kg": 0.01,
                                                    "capacity.step_kg": 0.2}))
    assert result.dlcc_kg is not None
    figure = plots.capacity_curve(result)
    closing(figure)
    labels = [t.get_text() for name in ("error", "torque")
              for t in panel_axes(figure, name)[0].get_legend().get_texts()]
    assert f"error bound {1e3 * result.error_bound_m:g} mm" in labels
    assert any(label.startswith("motor bound 1") for label in labels)
    assert any(label.startswith(f"DLCC {result.dlcc_kg:.3f} kg") for label in labels)
    for name in ("error", "torque"):
        axes = panel_axes(figure, name)
        assert len(evaluation_points(axes)) == len(result.evaluations)
        low, high = axes[0].get_xlim()
        assert all(low <= p.capacity_kg <= high for p in result.constraints)
    ceiling = f"search ceiling {result.ceiling_kg:g} kg"
    assert any(ceiling in text for text in all_texts(figure))
    texts_inside(figure)


def synthetic_controllers():
    """A comparison of three laws (no simulation): fl binds on the error bound at 0.05 kg
    (torque 6 kg), pid-fl diverges at every payload, adaptive holds up to the ceiling."""
    from dataclasses import replace

    from dlcc.analysis.capacity_search import ConstraintCapacity
    from dlcc.analysis.controllers import ControllersResult
    from dlcc.outcomes import RunStatus, SearchStatus, SweepStatus

    fl = synthetic_capacity()
    unstable = synthetic_capacity(payloads=(0.1, 0.0), diverged=(0.1, 0.0))
    unstable = replace(unstable, dlcc_kg=0.0, limited_by=("error", "torque"),
                       status=SearchStatus.ZERO, constraints=tuple(
                           ConstraintCapacity(p.constraint, 0.0, SearchStatus.ZERO, 0.0, 1, 0.01)
                           for p in unstable.constraints))
    assert all(e.status == RunStatus.DIVERGED for e in unstable.evaluations)
    held = replace(fl, dlcc_kg=10.0, limited_by=(), status=SearchStatus.ABOVE_CEILING,
                   constraints=tuple(ConstraintCapacity(p.constraint, 10.0,
                                                        SearchStatus.ABOVE_CEILING, None, None,
                                                        None) for p in fl.constraints))
    return ControllersResult(scenario="synthetic", laws=("fl", "pid-fl", "adaptive"),
                             capacities=(fl, unstable, held), status=SweepStatus.COMPLETE)


def test_controllers_figure_has_a_row_per_law_saying_its_dlcc_and_divergence(closing):
    result = synthetic_controllers()
    figure = plots.controllers_figure(result)
    closing(figure)
    ax = next(a for a in figure.axes if a.get_label() == "capacities")
    assert ax.get_xscale() == "log"  # 0.05 to 10 kg
    stub = [a for a in figure.axes if a is not ax and a.get_shared_y_axes().joined(a, ax)
            and a.get_label() != "answers"]
    assert len(stub) == 1  # payload 0 left of the break: the log axis cannot show it
    # one row per law, the diverged one named so (on the leftmost axes)
    assert [t.get_text() for t in stub[0].get_yticklabels()] == [
        "fl", "pid-fl\n(diverged)", "adaptive"]
    dlcc = {}
    for axes in [ax, *stub]:
        for line in axes.get_lines():
            if line.get_gid() == "dlcc":
                dlcc[int(line.get_ydata()[0])] = float(line.get_xdata()[0])
    assert dlcc == {0: 0.05, 1: 0.0, 2: 10.0}  # every row has its DLCC drawn, 0 on the stub
    low, high = ax.get_xlim()
    assert low < 0.05 and 10.0 < high
    words = next(a for a in figure.axes if a.get_label() == "answers")
    rows = {int(round(t.get_position()[1])): t.get_text() for t in words.texts}
    assert rows == {0: "DLCC 0.050 kg: error bound, joint 5 at t = 4.500 s",
                    1: "DLCC 0.000 kg: the closed loop diverged at every payload evaluated (2)",
                    2: "DLCC >= 10.000 kg: no bound broken below the search ceiling"}
    # the diverged row is drawn (hatched), not left empty
    assert any(p.get_hatch() and p.get_bbox().y0 < 1 < p.get_bbox().y1 for p in ax.patches)
    texts_inside(figure)


@pytest.fixture(scope="module")
def twolink_optimal():
    """The optimal-control DLCC of twolink-ptp on 10 and 20 intervals (Hermite-Simpson)."""
    from dlcc.analysis.optimal import optimal_capacity

    return optimal_capacity("twolink-ptp", intervals=10, refinements=1, check_replay=False)


def test_optimal_figures_name_their_transcription_and_draw_the_binding_bound(twolink_optimal,
                                                                            closing):
    result = twolink_optimal
    best = result.best
    assert best.transcription == "hermite-simpson"
    joints = plots.optimal_joints(result)
    closing(joints)
    assert "Hermite-Simpson collocation" in joints.get_suptitle()
    labels = [t.get_text() for t in joints.legends[0].get_texts()]
    assert "collocation nodes (interval ends)" in labels and "shooting nodes" not in labels
    convergence = plots.optimal_convergence(result)
    closing(convergence)
    assert "Hermite-Simpson collocation" in convergence.axes[0].get_xlabel()
    torques = plots.optimal_torques(result)
    closing(torques)
    assert "Hermite-Simpson collocation" in torques.get_suptitle()
    binding = 0
    for j, ax in enumerate(torques.axes[:best.u.shape[1]]):
        stall = 0.5 * (best.u_max[0, j] - best.u_min[0, j])
        for gid, level, riding in (
                ("binding U_max", 1.0, best.u_max[:, j] - best.u[:, j]
                 < plots.BINDING_SHARE * stall),
                ("binding U_min", -1.0, best.u[:, j] - best.u_min[:, j]
                 < plots.BINDING_SHARE * stall)):
            lines = [line for line in ax.get_lines() if line.get_gid() == gid]
            assert len(lines) == int(riding.any())
            if lines:  # drawn on its bound exactly where the torque rides it
                y = np.asarray(lines[0].get_ydata(), dtype=float)
                np.testing.assert_array_equal(np.isfinite(y), riding)
                assert set(y[np.isfinite(y)]) == {level}
                binding += 1
        assert any(t.get_text().startswith("at its bound ") for t in ax.texts)
    assert binding >= 2  # the optimum rides the motors' bounds (bang-bang)
    if best.bound_excess_joint is not None:
        excess = [line for line in torques.axes[best.bound_excess_joint - 1].get_lines()
                  if line.get_gid() == "excess"]
        assert len(excess) == 1
        np.testing.assert_allclose(excess[0].get_xdata(), [best.bound_excess_time_s],
                                   atol=np.diff(best.t).max())


def test_tracking_error_overlay_marks_each_maximum(circle_runs, closing):
    figure = plots.tracking_error(circle_runs)
    closing(figure)
    texts = [t.get_text() for t in figure.axes[0].get_legend().get_texts()]
    for run in circle_runs:
        assert (f"max {1e3 * run.metrics.max_error_m:.2f} mm at "
                f"{run.metrics.max_error_time_s:.2f} s") in texts


def _point(wn, zeta, error, ratio, dlcc, pareto=False):
    return TradeoffPoint(natural_frequency=wn, damping_ratio=zeta, kp=wn**2, kd=2 * zeta * wn,
                         max_error_m=error, max_torque_ratio=ratio, saturated=ratio > 1,
                         status="ok", dlcc_kg=dlcc, limited_by=("error",), pareto=pareto)


def test_pareto_figure_plain_ticks_separate_labels_best_point(closing):
    rng = np.random.default_rng(3)
    points = [_point(wn, zeta, 0.04 / wn * (1 + 0.05 * rng.random()),
                     0.75 + 0.01 * wn * zeta, 0.1 * wn, pareto=zeta == 1.0)
              for zeta in (0.7, 1.0, 1.5) for wn in (4, 6, 8, 10, 12, 15, 20, 25)]
    best = max(points, key=lambda p: p.dlcc_kg)
    result = TradeoffResult(scenario="test", payload_kg=0.3, error_bound_m=0.01, points=points,
                            best_capacity=best)
    figure = plots.pareto(result)
    closing(figure)
    ax = figure.axes[0]
    figure.canvas.draw()
    ticks = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
    assert ticks and all("^" not in t and "times" not in t for t in ticks)
    renderer = figure.canvas.get_renderer()
    boxes = [a.get_window_extent(renderer) for a in ax.texts]
    assert len(boxes) >= 12  # most of the 24 points are labelled
    for i, first in enumerate(boxes):
        for second in boxes[i + 1:]:
            assert not first.overlaps(second)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith(f"largest DLCC {best.dlcc_kg:.3f} kg") for t in texts)


def test_compare_path_shows_the_distance_against_time(seed6r, closing):
    from dlcc.analysis.compare import JointLog, compare_logs

    t = np.linspace(0.0, 1.0, 51)
    q = np.outer(t, [0.2, -0.1, 0.3, 0.0, 0.1, 0.0])
    offset = np.r_[0.0, 2e-3, 0.0, 0.0, 0.0, 0.0] * t[:, None]
    comparison = compare_logs(seed6r, JointLog(t, q), JointLog(t, q + offset))
    figure = comparison.plot()
    closing(figure)
    line = figure.axes[1].get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), t)
    np.testing.assert_allclose(line.get_ydata(), 1e3 * np.linalg.norm(
        comparison.tool_measured - comparison.tool_simulated, axis=1))
    assert line.get_ydata()[-1] > line.get_ydata()[1] > 0.0


def cheap_study(folder, kind: str):
    """A capacity study on twolink-ptp: a 2 x 2 grid or a two-parameter sensitivity."""
    path = folder / f"{kind}.toml"
    body = {"grid": """
        [[parameters]]
        name = "motion duration"
        path = "trajectory.duration"
        values = [1.2, 2.5]
        [[parameters]]
        path = "controller.natural_frequency"
        values = [6.0, 20.0]
        """, "sensitivity": """
        [sensitivity]
        change = 0.2
        [[parameters]]
        path = "robot.links[*].mass"
        spread = "factor"
        [[parameters]]
        path = "controller.natural_frequency"
        low = 8.0
        high = 20.0
        """, "monte-carlo": """
        [monte_carlo]
        samples = 24
        seed = 7
        [[parameters]]
        path = "robot.links[*].mass"
        spread = "factor"
        distribution = "uniform"
        low = 0.6
        high = 1.4
        """}[kind]
    path.write_text(textwrap.dedent(f"""
        name = "{kind}"
        scenario = "twolink-ptp"
        type = "{kind}"
        compute = "capacity"
        [set]
        "capacity.resolution_kg" = 0.01
        "capacity.step_kg" = 0.2
        """) + textwrap.dedent(body))
    return path


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    from dlcc.analysis.study import run_study

    folder = tmp_path_factory.mktemp("studies")
    return {kind: run_study(cheap_study(folder, kind), executor="threads")
            for kind in ("grid", "sensitivity", "monte-carlo")}


def test_study_map_marks_the_binding_constraint_of_every_cell(studies, closing):
    result = studies["grid"]
    figure = plots.study_map(result)
    closing(figure)
    ax = figure.axes[0]
    by_label = {}
    for collection in ax.collections:
        label = collection.get_label()
        if label.startswith(("limited by", "above the search ceiling")):
            by_label[label] = {tuple(xy) for xy in np.asarray(collection.get_offsets())}
    expected = {}
    for point in result.points:
        if point.computed:
            name = point.measures.get("limited_by") or ""
            name = " and ".join(name) if isinstance(name, list | tuple) else name
            label = f"limited by {name}" if name else "above the search ceiling"
            expected.setdefault(label, set()).add(tuple(point.numbers[:2]))
    assert by_label == expected and sum(map(len, expected.values())) == 4
    texts_inside(figure)
    assert ax.get_xlabel() == "motion duration (s)"


def test_tornado_rows_say_their_low_and_high_settings(studies, closing):
    result = studies["sensitivity"]
    figure = plots.study_tornado(result)
    closing(figure)
    ax = figure.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    masses = next(label for label in labels if label.startswith("robot.links[1].mass"))
    assert masses.endswith("low x0.8, high x1.2")
    gains = next(label for label in labels if label.startswith("controller.natural_frequency"))
    assert gains.endswith("low 8 rad/s, high 20 rad/s")
    ranking = {row["parameter"]: row for row in result.summary()["ranking"]}
    annotations = [t.get_text() for t in ax.texts]
    for row in ranking.values():
        for side in ("low", "high"):
            if row[side] is not None:
                assert any(text.startswith(f"{row[side]:.4g} ({side} ") for text in annotations)
    texts_inside(figure)



@pytest.mark.slow
def test_animate_frames_have_the_requested_size_and_dpi(tmp_path, capsys):
    from PIL import Image

    from dlcc.cli import main

    run = tmp_path / "run"
    assert main(["simulate", "twolink-ptp", "--no-plots", "--out", str(run)]) == 0
    for argv, pixels in (([], 800), (["--size", "4", "--dpi", "50"], 200)):
        out = tmp_path / "arm.gif"
        assert main(["animate", str(run), "--out", str(out), "--frames", "3", *argv]) == 0
        assert f"{pixels} x {pixels} pixels" in capsys.readouterr().out
        with Image.open(out) as image:
            assert image.size == (pixels, pixels) and image.n_frames == 3
    for argv in (["--dpi", "5"], ["--size", "0"], ["--size", "nan"]):
        assert main(["animate", str(run), "--out", str(tmp_path / "x.gif"), *argv]) == 2
        err = capsys.readouterr().err
        assert argv[0] in err and "Traceback" not in err


def test_study_histogram_bins_on_the_search_grid(studies, closing):
    result = studies["monte-carlo"]
    grid = 0.01  # the study's capacity.resolution_kg
    values = result.values()
    values = values[np.isfinite(values)]
    np.testing.assert_allclose(values / grid, np.round(values / grid), atol=1e-9)  # on the grid
    figure = plots.study_histogram(result)
    closing(figure)
    ax = figure.axes[0]
    bars = ax.patches
    edges = np.array([bar.get_x() for bar in bars] + [bars[-1].get_x() + bars[-1].get_width()])
    # every edge halfway between two grid values, every bin the same number of grid values
    np.testing.assert_allclose(edges / grid - 0.5, np.round(edges / grid - 0.5), atol=1e-9)
    widths = np.round(np.diff(edges) / grid)
    assert len(set(widths)) == 1 and widths[0] >= 1
    assert edges[0] < values.min() and values.max() < edges[-1]
    assert sum(bar.get_height() for bar in bars) == values.size
    assert plots.search_grid(result) == grid  # the study's resolution, from its scenario
    # quantiles written to the grid's decimals, as the CLI writes a capacity in kg
    stats = result.summary()[result.measure]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"5 % quantile {stats['q05']:.2f} kg" in labels
    assert f"median {stats['q50']:.2f} kg" in labels


def test_controllers_figure_draws_the_optimal_bound_where_the_result_has_one(closing):
    """With an optimal-control bound (dlcc controllers --optimal-bound) the figure draws it at
    its value, inside the axis, and the title gives the best law's share of it; without, it
    says how to get one. The bound travels through the record."""
    import dataclasses

    from dlcc.analysis.controllers import ControllersResult

    plain = synthetic_controllers()
    result = dataclasses.replace(plain, optimal_bound_kg=40.0)
    figure = plots.controllers_figure(result)
    closing(figure)
    ax = next(a for a in figure.axes if a.get_label() == "capacities")
    (line,) = [g for g in ax.get_lines() if g.get_gid() == "optimal bound"]
    assert float(line.get_xdata()[0]) == 40.0
    low, high = ax.get_xlim()
    assert low < 40.0 < high
    assert ("optimal bound for exact tracking 40.000 kg; the best law carries 25 % of it; a "
            "law may exceed it by using the error allowance") in figure._suptitle.get_text()
    without = plots.controllers_figure(plain)
    closing(without)
    assert "--optimal-bound" in without._suptitle.get_text()
    back = ControllersResult.from_dict(result.as_dict())
    assert back.optimal_bound_kg == 40.0 and "optimal_bound_kg" not in plain.as_dict()
