"""Figures: what a reader needs is on them (equal axes, ends marked, bounds, clipping, labels)."""

from __future__ import annotations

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


def test_torque_panels_are_scaled_to_the_data_and_clipping_is_marked(circle_runs, closing):
    accuracy = circle_runs[1]
    figure = plots.joint_torques(accuracy)
    closing(figure)
    clipped = (accuracy.tau_command > accuracy.tau_max) | (accuracy.tau_command < accuracy.tau_min)
    assert clipped[:, 1].any() and not clipped[:, 3].any()
    for j, ax in enumerate(figure.axes[:6]):
        low, high = ax.get_ylim()
        data = np.r_[accuracy.tau_command[:, j], accuracy.tau_applied[:, j]]
        assert low <= data.min() and data.max() <= high
        bounds = np.r_[accuracy.tau_min[:, j], accuracy.tau_max[:, j]]
        drawn = [line for line in ax.get_lines() if line.get_linestyle() in (":", "-.")]
        texts = " ".join(t.get_text() for t in ax.texts)
        # Every bound is either drawn inside the view or named as off scale in the panel.
        for line in drawn:
            values = np.asarray(line.get_ydata())
            assert low <= values.min() and values.max() <= high
        assert len(drawn) == 2 or "off scale" in texts
        if len(drawn) == 0:  # a bound far away must not flatten the data
            assert high - low < 0.5 * (bounds.max() - bounds.min())
    # Joint 2's clipped samples are marked (x) and shaded; joint 4 has none.
    marks = [line for line in figure.axes[1].get_lines() if line.get_marker() == "x"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == clipped[:, 1].sum()
    assert figure.axes[1].collections and not figure.axes[3].collections
    legend = figure.legends[0]
    assert {"commanded", "U_max(w)", "U_min(w)", "clipped (shaded)"} <= {
        t.get_text() for t in legend.get_texts()}


def test_tracking_error_overlay_marks_each_maximum(circle_runs, closing):
    figure = plots.tracking_error(circle_runs)
    closing(figure)
    texts = [t.get_text() for t in figure.axes[0].get_legend().get_texts()]
    for run in circle_runs:
        assert f"max {1e3 * run.metrics.max_error_m:.2f} mm at " \
               f"{run.metrics.max_error_time_s:.2f} s" in texts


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
