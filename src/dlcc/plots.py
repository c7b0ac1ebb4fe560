"""Figures of results. The only module that imports matplotlib (Agg: files, never windows).

Each function takes a result and returns a matplotlib Figure; none calls show().
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

JOINTS = 6


def _grid(title: str) -> tuple[Figure, np.ndarray]:
    figure, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True, constrained_layout=True)
    figure.suptitle(title)
    return figure, axes.ravel()


def _angle_grid(title: str, t: np.ndarray, series: list[tuple[np.ndarray, str, str]]) -> Figure:
    """Six joint-angle panels (rad) against time (s), one line per (values, style, label)."""
    figure, axes = _grid(title)
    for j, ax in enumerate(axes[:JOINTS]):
        for values, style, label in series:
            ax.plot(t, values[:, j], style, label=label)
        ax.set_ylabel(f"q{j + 1} (rad)")
        ax.grid(alpha=0.3)
    axes[0].legend()
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    return figure


def joint_angles(result) -> Figure:
    """Desired vs actual joint angles (rad) against time."""
    return _angle_grid(f"{result.scenario}: joint angles (payload {result.payload_kg:g} kg)",
                       result.t, [(result.q_d, "--", "desired"), (result.q, "-", "actual")])


def joint_torques(result) -> Figure:
    """Commanded and applied torques with the speed-dependent bounds (paper Figs. 5 and 8)."""
    figure, axes = _grid(f"{result.scenario}: joint torques and motor bounds")
    for j, ax in enumerate(axes[:JOINTS]):
        ax.plot(result.t, result.tau_command[:, j], label="commanded")
        ax.plot(result.t, result.tau_applied[:, j], "--", label="applied")
        ax.plot(result.t, result.tau_max[:, j], "r:", label="U_max(w)")
        ax.plot(result.t, result.tau_min[:, j], "r-.", label="U_min(w)")
        ax.set_ylabel(f"U{j + 1} (N m)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    return figure


def path_3d(result, measured: np.ndarray | None = None, measured_label: str = "measured"
            ) -> Figure:
    """End-effector path desired vs actual in 3D (paper Figs. 4, 7, 12), in m."""
    figure = plt.figure(figsize=(7, 6), constrained_layout=True)
    ax = figure.add_subplot(projection="3d")
    desired, actual = result.tool_position_desired, result.tool_position
    ax.plot(*desired.T, "--", label="desired")
    ax.plot(*actual.T, label="simulated")
    if measured is not None:
        ax.plot(*measured.T, ":", label=measured_label)
    ax.scatter(*actual[0], marker="o", color="k", label="start")
    ax.scatter(*actual[-1], marker="x", color="k", label="end")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{result.scenario}: end-effector path")
    ax.legend()
    return figure


def tracking_error(result) -> Figure:
    """Cartesian error e(t) of Eq. 24 (mm) with the error bound (paper Fig. 9)."""
    figure, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    error = np.linalg.norm(result.tool_position_desired - result.tool_position, axis=1)
    ax.plot(result.t, 1e3 * error, label="e(t)")
    ax.axhline(1e3 * result.error_bound_m, color="r", ls="--", label="bound")
    m = result.metrics
    ax.plot(m.max_error_time_s, 1e3 * m.max_error_m, "ko",
            label=f"max {1e3 * m.max_error_m:.2f} mm at {m.max_error_time_s:.2f} s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error (mm)")
    ax.set_title(f"{result.scenario}: Cartesian tracking error (payload {result.payload_kg:g} kg)")
    ax.grid(alpha=0.3)
    ax.legend()
    return figure


def capacity_curve(result) -> Figure:
    """Max error and max torque ratio against payload, with the bounds and the DLCC marked."""
    evaluations = sorted(result.evaluations, key=lambda e: e.payload_kg)
    payload = np.array([e.payload_kg for e in evaluations])
    error = np.array([e.max_error_m for e in evaluations])
    ratio = np.array([e.max_torque_ratio for e in evaluations])
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                         constrained_layout=True)
    top.plot(payload, 1e3 * error, "o-", ms=3)
    top.axhline(1e3 * result.error_bound_m, color="r", ls="--", label="error bound")
    top.set_ylabel("max Cartesian error (mm)")
    bottom.plot(payload, ratio, "o-", ms=3, color="tab:orange")
    bottom.axhline(1.0, color="r", ls="--", label="motor bound")
    bottom.set_ylabel("max torque / available torque")
    bottom.set_xlabel("payload (kg)")
    if result.dlcc_kg is not None:
        for ax in (top, bottom):
            ax.axvline(result.dlcc_kg, color="k", ls=":",
                       label=f"DLCC {result.dlcc_kg:.3f} kg ({result.limited_by or 'ceiling'})")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title(f"{result.scenario}: dynamic load carrying capacity")
    return figure


def pareto(result) -> Figure:
    """Max error against max torque ratio over the gain grid, Pareto front and DLCC."""
    figure, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    points = [p for p in result.points if p.status == "ok"]
    errors = np.array([1e3 * p.max_error_m for p in points])
    ratios = np.array([p.max_torque_ratio for p in points])
    capacity = np.array([np.nan if p.dlcc_kg is None else p.dlcc_kg for p in points])
    if np.all(np.isnan(capacity)):
        ax.scatter(ratios, errors, color="tab:blue", label="gain points")
    else:
        shown = ax.scatter(ratios, errors, c=capacity, cmap="viridis", label="gain points")
        figure.colorbar(shown, ax=ax, label="DLCC (kg)")
    front = result.pareto_front
    ax.plot([p.max_torque_ratio for p in front], [1e3 * p.max_error_m for p in front], "k--",
            label="Pareto front")
    for p in points:
        ax.annotate(f"{p.natural_frequency:g}/{p.damping_ratio:g}",
                    (p.max_torque_ratio, 1e3 * p.max_error_m), fontsize=6)
    ax.axhline(1e3 * result.error_bound_m, color="r", ls=":", label="error bound")
    ax.axvline(1.0, color="r", ls="-.", label="motor bound")
    ax.set_xlabel("max torque / available torque")
    ax.set_ylabel("max Cartesian error (mm)")
    ax.set_yscale("log")
    ax.set_title(f"{result.scenario}: accuracy vs torque (labels wn/zeta), "
                 f"payload {result.payload_kg:g} kg")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return figure


def compare_joint_angles(comparison) -> Figure:
    """Joint angles simulated vs measured (paper Fig. 11), rad."""
    return _angle_grid("joint angles: simulation vs measurement", comparison.t,
                       [(comparison.q_simulated, "-", "simulated"),
                        (comparison.q_measured, "--", "measured")])


def compare_path(comparison) -> Figure:
    """End-effector trajectories simulated vs measured in 3D (paper Fig. 12), m."""
    figure = plt.figure(figsize=(7, 6), constrained_layout=True)
    ax = figure.add_subplot(projection="3d")
    ax.plot(*comparison.tool_simulated.T, label="simulated")
    ax.plot(*comparison.tool_measured.T, "--", label="measured")
    ax.scatter(*comparison.tool_simulated[-1], marker="x", color="k", label="simulated end")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    d = comparison.summary["cartesian_difference_m"]
    ax.set_title(f"end-effector: simulation vs measurement (max diff {1e3 * d['max']:.2f} mm)")
    ax.legend()
    return figure


def close(figure: Figure) -> None:
    plt.close(figure)
