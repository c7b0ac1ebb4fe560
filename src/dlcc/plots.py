"""Figures of results. The only module that imports matplotlib (Agg: files, never windows).

Each function takes a result and returns a matplotlib Figure; none calls show(). The run
figures (joint angles, torques, 3D path, tracking error) also take a sequence of simulation
results and overlay them, as the paper's Figs. 7-9 overlay its two circle cases.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator  # noqa: E402

from dlcc.outcomes import RunStatus  # noqa: E402

COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]
OFF_SCALE = 1.6  # a torque bound further than this times the data's extent is written, not drawn


def _runs(results) -> list:
    """One result or a sequence of them, as a list."""
    return list(results) if isinstance(results, Sequence) else [results]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two runs share a reference (drawn once when overlaid)."""
    return a.shape == b.shape and np.allclose(a, b)


def run_labels(runs: list) -> list[str]:
    """Legend labels of overlaid runs: scenario and payload, numbered if they repeat."""
    labels = [f"{r.scenario}, {r.payload_kg:g} kg" for r in runs]
    if len(set(labels)) < len(labels):
        labels = [f"{i + 1}: {label}" for i, label in enumerate(labels)]
    return labels


def _title(runs: list, what: str) -> str:
    if len(runs) == 1:
        return f"{runs[0].scenario}: {what} (payload {runs[0].payload_kg:g} kg)"
    return f"{what}: {len(runs)} runs"


def _grid(title: str, dof: int) -> tuple[Figure, np.ndarray]:
    """One panel per joint, two columns (one for a single joint), sharing the time axis."""
    columns = 1 if dof == 1 else 2
    rows = -(-dof // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(11, 2.5 * rows + 0.5), sharex=True,
                                layout="constrained", squeeze=False)
    figure.suptitle(title)
    axes = axes.ravel()
    for spare in axes[dof:]:
        spare.set_visible(False)
    return figure, axes[:dof]


def _finish_grid(figure: Figure, axes: np.ndarray, columns: int = 4) -> None:
    """Time labels on the bottom row; one legend above the panels, so it hides no data."""
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    figure.legend(unique.values(), unique.keys(), loc="outside lower center", ncol=columns,
                  fontsize=8)


def _angle_grid(title: str, series: list[tuple[np.ndarray, np.ndarray, dict, str]]) -> Figure:
    """Six joint-angle panels (rad) against time (s), one line per (t, values, style, label)."""
    figure, axes = _grid(title, series[0][1].shape[1])
    for j, ax in enumerate(axes):
        for t, values, style, label in series:
            ax.plot(t, values[:, j], label=label, **style)
        ax.set_ylabel(f"q{j + 1} (rad)")
        ax.grid(alpha=0.3)
    _finish_grid(figure, axes)
    return figure


def joint_angles(results) -> Figure:
    """Desired vs actual joint angles (rad) against time; several runs are overlaid."""
    runs = _runs(results)
    series = []
    for index, (colour, run, label) in enumerate(zip(COLOURS, runs, run_labels(runs),
                                                     strict=False)):
        if index == 0 or not _same(run.q_d, runs[0].q_d):
            series.append((run.t, run.q_d, {"color": "0.35", "ls": "--", "lw": 1.0},
                           "desired" if index == 0 else f"desired ({label})"))
        series.append((run.t, run.q, {"color": colour}, "actual" if len(runs) == 1 else label))
    return _angle_grid(_title(runs, "joint angles"), series)


def _clipped(run) -> np.ndarray:
    """(N, dof) mask of samples where the command lies beyond its motor bound (clipped)."""
    return (run.tau_command > run.tau_max) | (run.tau_command < run.tau_min)


def _shade(ax, t: np.ndarray, values: np.ndarray, mask: np.ndarray, colour: str) -> None:
    """Shade the clipped spans and mark the clipped samples (a span may be a few ms wide)."""
    if mask.any():
        ax.fill_between(t, 0.0, 1.0, where=mask, transform=ax.get_xaxis_transform(),
                        color=colour, alpha=0.18, lw=0, step="mid")
        ax.plot(t[mask], values[mask], "x", color=colour, ms=4)


def joint_torques(results) -> Figure:
    """Commanded and applied torques (N m) with the speed-dependent bounds (paper Figs. 5, 8).

    Each panel is scaled to its joint's torques; a bound far outside them is written in the
    panel instead of flattening the data. Shaded and marked: where the motor clips the command.
    Several runs are overlaid, one colour each.
    """
    from matplotlib.lines import Line2D

    runs = _runs(results)
    single = len(runs) == 1
    figure, axes = _grid(_title(runs, "joint torques and motor bounds"),
                         runs[0].tau_command.shape[1])
    colours = [COLOURS[0]] if single else COLOURS[:len(runs)]
    bound_styles = (("tau_max", ":", "U_max(w)"), ("tau_min", "-.", "U_min(w)"))
    for j, ax in enumerate(axes):
        data = np.concatenate([np.r_[r.tau_command[:, j], r.tau_applied[:, j]] for r in runs])
        low, high = data.min(), data.max()
        extent = max(high - low, 1e-3 * max(abs(low), abs(high), 1.0))
        centre = 0.5 * (high + low)
        view_lo, view_hi = centre - 0.5 * OFF_SCALE * extent, centre + 0.5 * OFF_SCALE * extent
        for colour, run in zip(colours, runs, strict=False):
            ax.plot(run.t, run.tau_command[:, j], color=colour, lw=1.2)
            ax.plot(run.t, run.tau_applied[:, j], color=COLOURS[1] if single else colour,
                    ls="--", lw=1.0)
        off_scale = []
        for key, style, name in bound_styles:
            values = np.concatenate([getattr(r, key)[:, j] for r in runs])
            if values.min() <= view_hi and values.max() >= view_lo:
                for colour, run in zip(colours, runs, strict=False):
                    ax.plot(run.t, getattr(run, key)[:, j], color="r" if single else colour,
                            ls=style, lw=1.0)
                view_lo, view_hi = min(view_lo, values.min()), max(view_hi, values.max())
            else:
                off_scale.append(f"{name} {values.min():.3g} to {values.max():.3g}")
        for colour, run in zip(colours, runs, strict=False):
            _shade(ax, run.t, run.tau_command[:, j], _clipped(run)[:, j],
                   "r" if single else colour)
        margin = 0.08 * (view_hi - view_lo)
        ax.set_ylim(view_lo - margin, view_hi + margin)
        if off_scale:
            ax.text(0.01, 0.02, "off scale: " + ", ".join(off_scale) + " N m",
                    transform=ax.transAxes, fontsize=7, color="0.3")
        ax.set_ylabel(f"U{j + 1} (N m)")
        ax.grid(alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    grey = "0.3"
    handles = [Line2D([], [], color=COLOURS[0] if single else grey, label="commanded"),
               Line2D([], [], color=COLOURS[1] if single else grey, ls="--", label="applied"),
               *(Line2D([], [], color="r" if single else grey, ls=style, label=name)
                 for _, style, name in bound_styles),
               Line2D([], [], color="r" if single else grey, marker="x", ls="",
                      label="clipped (shaded)")]
    if not single:
        handles += [Line2D([], [], color=c, lw=4, label=label)
                    for c, label in zip(colours, run_labels(runs), strict=False)]
    figure.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8)
    return figure


def equal_aspect_3d(ax, points: np.ndarray) -> None:
    """Equal scale on the three axes of a 3D plot, around (N, 3) points (m)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.55 * max(float(np.max(hi - lo)), 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def _axes_3d(figure: Figure, position=111):
    ax = figure.add_subplot(position, projection="3d")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    return ax


def _mark_ends(ax, start: np.ndarray, target: np.ndarray, labelled: bool) -> None:
    ax.scatter(*start, marker="o", s=110, facecolors="none", edgecolors="tab:green",
               linewidths=2.0, depthshade=False, label="start" if labelled else None)
    ax.scatter(*target, marker="*", s=90, color="tab:red", depthshade=False,
               label="target" if labelled else None)


def face_path(ax, points: np.ndarray) -> None:
    """Turn the 3D view towards a closed planar path's normal (a circle seen nearly face on)."""
    centred = points - points.mean(axis=0)
    _, spread, axes = np.linalg.svd(centred, full_matrices=False)
    closed = np.linalg.norm(points[-1] - points[0]) < 0.1 * np.ptp(points, axis=0).max()
    if not closed or spread[0] <= 0.0 or spread[2] > 0.2 * spread[0]:
        return
    normal = axes[2] * np.sign(axes[2][np.argmax(np.abs(axes[2]))])
    azimuth = np.degrees(np.arctan2(normal[1], normal[0]))
    elevation = np.degrees(np.arcsin(np.clip(normal[2], -1.0, 1.0)))
    ax.view_init(elev=elevation + 20.0, azim=azimuth + 35.0)


def path_3d(results, measured: np.ndarray | None = None, measured_label: str = "measured"
            ) -> Figure:
    """End-effector path desired vs actual in 3D, equal axes (paper Figs. 4, 7, 12), in m."""
    runs = _runs(results)
    figure = plt.figure(figsize=(7, 6.5), layout="constrained")
    ax = _axes_3d(figure)
    points = []
    for index, (colour, run, label) in enumerate(zip(COLOURS, runs, run_labels(runs),
                                                     strict=False)):
        desired, actual = run.tool_position_desired, run.tool_position
        if index == 0 or not _same(desired, runs[0].tool_position_desired):
            ax.plot(*desired.T, "--", color="0.35", lw=1.0,
                    label="desired" if index == 0 else f"desired ({label})")
        ax.plot(*actual.T, color=colour if len(runs) > 1 else COLOURS[0],
                label="actual" if len(runs) == 1 else label)
        if index == 0:
            _mark_ends(ax, desired[0], run.goal_position, labelled=True)
        points += [desired, actual]
    if measured is not None:
        ax.plot(*measured.T, ":", label=measured_label)
        points.append(measured)
    equal_aspect_3d(ax, np.vstack(points))
    face_path(ax, runs[0].tool_position_desired)
    ax.set_title(_title(runs, "end-effector path"))
    ax.legend(fontsize=8, loc="upper left")
    return figure


def tracking_error(results) -> Figure:
    """Cartesian error e(t) of Eq. 24 (mm) with the error bound (paper Fig. 9)."""
    runs = _runs(results)
    figure, ax = plt.subplots(figsize=(8, 4), layout="constrained")
    for colour, run, label in zip(COLOURS, runs, run_labels(runs), strict=False):
        error = run.tracking_error
        m = run.metrics
        name = "e(t)" if len(runs) == 1 else label
        ax.plot(run.t, 1e3 * error, color=colour, label=name)
        ax.plot(m.max_error_time_s, 1e3 * m.max_error_m, "o", color=colour, mec="k",
                label=f"max {1e3 * m.max_error_m:.2f} mm at {m.max_error_time_s:.2f} s")
    bounds = sorted({run.error_bound_m for run in runs})
    for bound in bounds:
        ax.axhline(1e3 * bound, color="r", ls="--", label=f"bound {1e3 * bound:g} mm")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error (mm)")
    ax.set_ylim(bottom=0.0)
    ax.set_title(_title(runs, "Cartesian tracking error"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return figure


def capacity_curve(result) -> Figure:
    """Max error and max torque ratio against payload, with the bounds and the DLCC marked."""
    evaluations = sorted(result.evaluations, key=lambda e: e.payload_kg)
    payload = np.array([e.payload_kg for e in evaluations])
    error = np.array([e.max_error_m for e in evaluations])
    ratio = np.array([e.max_torque_ratio for e in evaluations])
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                         layout="constrained")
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
                       label=f"DLCC {result.dlcc_kg:.3f} kg "
                             f"({_binding_text(result.limited_by) or 'ceiling'})")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title(f"{result.scenario}: dynamic load carrying capacity")
    return figure


def _plain_log_ticks(axis) -> None:
    """Log-axis ticks at 1, 2, 5 x 10^k written as plain numbers (2, 5, 10, 20 ...)."""
    axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(FuncFormatter(lambda value, _: ""))


_LABEL_OFFSETS = ((6, 4), (6, -11), (-6, 4), (-6, -11), (0, 9), (0, -15), (12, -4), (-12, -4),
                  (14, 10), (-14, 10), (14, -18), (-14, -18))


def _place_labels(ax, xy: np.ndarray, texts: list[str], fontsize: float) -> None:
    """Annotate points, each label at the first offset (points) where it overlaps no other."""
    figure = ax.figure
    figure.canvas.draw()  # fixes the axis limits so display coordinates are final
    to_pixels = figure.dpi / 72.0
    anchors = ax.transData.transform(xy)
    taken = [(px - 4, py - 4, px + 4, py + 4) for px, py in anchors]  # the markers themselves
    width_per_char, height = 0.6 * fontsize * to_pixels, 1.2 * fontsize * to_pixels
    for (px, py), (x, y), text in zip(anchors, xy, texts, strict=True):
        w = width_per_char * len(text)
        for dx, dy in _LABEL_OFFSETS:
            left = px + dx * to_pixels - (w if dx < 0 else (0.5 * w if dx == 0 else 0))
            bottom = py + dy * to_pixels
            box = (left, bottom, left + w, bottom + height)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                       for b in taken):
                break
        else:
            continue  # no free place: leave this point unlabelled rather than overlap
        taken.append(box)
        ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points",
                    fontsize=fontsize, ha="right" if dx < 0 else ("center" if dx == 0
                                                                   else "left"),
                    va="bottom", color="0.2")


def pareto(result) -> Figure:
    """Max error against max torque ratio over the gain grid, Pareto front and best DLCC."""
    figure, ax = plt.subplots(figsize=(9, 6.5), layout="constrained")
    points = [p for p in result.points if p.status == RunStatus.OK]
    errors = np.array([1e3 * p.max_error_m for p in points])
    ratios = np.array([p.max_torque_ratio for p in points])
    capacity = np.array([np.nan if p.dlcc_kg is None else p.dlcc_kg for p in points])
    markers = dict(zip(sorted({p.damping_ratio for p in points}), "os^Dvp<>", strict=False))
    shown = None
    for zeta, marker in markers.items():
        mine = np.array([p.damping_ratio == zeta for p in points])
        if np.all(np.isnan(capacity)):
            ax.scatter(ratios[mine], errors[mine], marker=marker, color="tab:blue",
                       label=f"zeta {zeta:g}")
        else:
            shown = ax.scatter(ratios[mine], errors[mine], c=capacity[mine], marker=marker,
                               cmap="viridis", vmin=np.nanmin(capacity),
                               vmax=max(np.nanmax(capacity), np.nanmin(capacity) + 1e-9),
                               edgecolors="k", linewidths=0.4, label=f"zeta {zeta:g}")
    if shown is not None:
        figure.colorbar(shown, ax=ax, label="DLCC (kg)")
    front = result.pareto_front
    ax.plot([p.max_torque_ratio for p in front], [1e3 * p.max_error_m for p in front], "k--",
            lw=1.0, label="Pareto front")
    best = result.best_capacity
    if best is not None and best.status == RunStatus.OK:
        ax.scatter([best.max_torque_ratio], [1e3 * best.max_error_m], marker="*", s=420,
                   facecolors="none", edgecolors="tab:red", linewidths=2.0, zorder=5,
                   label=f"largest DLCC {best.dlcc_kg:.3f} kg (wn {best.natural_frequency:g}, "
                         f"zeta {best.damping_ratio:g})")
    ax.axhline(1e3 * result.error_bound_m, color="r", ls=":", label="error bound")
    ax.axvline(1.0, color="r", ls="-.", label="motor bound")
    ax.set_xlabel("max torque / available torque")
    ax.set_ylabel("max Cartesian error (mm)")
    ax.set_yscale("log")
    _plain_log_ticks(ax.yaxis)
    ax.set_title(f"{result.scenario}: accuracy vs torque at payload {result.payload_kg:g} kg "
                 "(labels: wn in rad/s)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper right")
    if points:
        _place_labels(ax, np.column_stack([ratios, errors]),
                      [f"{p.natural_frequency:g}" for p in points], fontsize=7)
    return figure


def compare_joint_angles(comparison) -> Figure:
    """Joint angles simulated vs measured (paper Fig. 11), rad."""
    return _angle_grid("joint angles: simulation vs measurement",
                       [(comparison.t, comparison.q_simulated, {}, "simulated"),
                        (comparison.t, comparison.q_measured, {"ls": "--"}, "measured")])


def compare_path(comparison) -> Figure:
    """End-effector paths simulated vs measured in 3D (paper Fig. 12), m, and their distance
    (mm) against time, which is too small to see on the path itself."""
    figure = plt.figure(figsize=(12, 5.5), layout="constrained")
    grid = figure.add_gridspec(1, 2, width_ratios=(1.0, 1.1))
    ax = _axes_3d(figure, grid[0])
    simulated, measured = comparison.tool_simulated, comparison.tool_measured
    ax.plot(*simulated.T, label="simulated")
    ax.plot(*measured.T, "--", label="measured")
    ax.scatter(*simulated[0], marker="o", s=40, color="tab:green", depthshade=False,
               label="start")
    ax.scatter(*simulated[-1], marker="x", s=40, color="k", depthshade=False,
               label="simulated end")
    equal_aspect_3d(ax, np.vstack([simulated, measured]))
    ax.legend(fontsize=8, loc="upper left")
    d = comparison.summary["cartesian_difference_m"]
    ax.set_title("end-effector path")
    right = figure.add_subplot(grid[1])
    difference = comparison.cartesian_difference
    right.plot(comparison.t, 1e3 * difference, color="tab:purple")
    right.plot(d["max_time_s"], 1e3 * d["max"], "ko",
               label=f"max {1e3 * d['max']:.2f} mm at {d['max_time_s']:.2f} s")
    right.set_xlabel("time (s)")
    right.set_ylabel("|p_measured - p_simulated| (mm)")
    right.set_ylim(bottom=0.0)
    overlap = comparison.summary.get("overlap_s", [comparison.t[0], comparison.t[-1]])
    right.set_title(f"distance over the compared span {overlap[0]:g}-{overlap[1]:g} s")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    figure.suptitle("end-effector: simulation vs measurement")
    return figure


def animate_run(result, frames: np.ndarray, path: Path, fps: int = 15) -> Path:
    """Write a GIF of the arm (stick figure) with its desired and actual tool paths.

    `frames` is (K, points, 3): the base, joint origins and tool point (m) at K instants
    spread evenly over result.t. Paths are thinned to a few hundred points to render fast.
    """
    from PIL import Image  # matplotlib's own image dependency

    frames = np.asarray(frames, dtype=float)
    index = np.linspace(0, len(result.t) - 1, len(frames)).round().astype(int)
    stride = max(1, len(result.t) // 400)
    desired = result.tool_position_desired[::stride]
    actual = result.tool_position
    figure = plt.figure(figsize=(5.0, 5.0), dpi=72)
    figure.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.93)
    ax = _axes_3d(figure)
    ax.plot(*desired.T, "--", color="0.35", lw=1.0, label="desired path")
    trail, = ax.plot([], [], [], color=COLOURS[0], lw=1.5, label="actual path")
    arm, = ax.plot([], [], [], "o-", color="0.15", lw=3, ms=4, mfc=COLOURS[1], label="arm")
    _mark_ends(ax, result.tool_position_desired[0], result.goal_position, labelled=True)
    equal_aspect_3d(ax, np.vstack([frames.reshape(-1, 3), desired, actual[::stride]]))
    ax.legend(fontsize=7, loc="upper left")
    title = figure.suptitle("", fontsize=9)

    images = []
    try:  # one draw per frame (matplotlib's animation writers draw each frame several times)
        for k, sample in enumerate(index):
            trail.set_data_3d(*actual[:sample + 1:stride].T)
            arm.set_data_3d(*frames[k].T)
            title.set_text(f"{result.scenario}, payload {result.payload_kg:g} kg, "
                           f"t = {result.t[sample]:.2f} s")
            figure.canvas.draw()
            rgb = Image.fromarray(np.asarray(figure.canvas.buffer_rgba())).convert("RGB")
            images.append(rgb.quantize(colors=128))
    finally:
        plt.close(figure)
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0)
    return Path(path)


_MEASURE_LABELS = {"dlcc_kg": "DLCC (kg)", "max_error_m": "max Cartesian error (m)"}
_BINDING_COLOURS = {"error": "tab:blue", "torque": "tab:red", "error and torque": "tab:purple",
                    "": "tab:green"}  # "": above the search ceiling


def _binding_text(names) -> str:
    """Binding constraint names (a tuple, or older text) as text: "error and torque"."""
    return " and ".join(names) if isinstance(names, tuple | list) else (names or "")


def _binding_label(name) -> str:
    name = _binding_text(name)
    return f"limited by {name}" if name else "above the search ceiling"


def study_figure(result) -> Figure | None:
    """The study's figure: a line (one grid parameter), a heat map (two), a histogram with
    the cumulative distribution (Monte Carlo) or a tornado chart (sensitivity); None for a
    grid of three or more parameters."""
    kind, columns = result.spec.kind, result.spec.columns()
    if kind == "monte-carlo":
        return study_histogram(result)
    if kind == "sensitivity":
        return study_tornado(result)
    if len(columns) == 1:
        return study_line(result)
    if len(columns) == 2:
        return study_map(result)
    return None


def _study_title(result, what: str) -> str:
    spec = result.spec
    scenario = Path(spec.scenario).stem if spec.scenario.endswith(".toml") else spec.scenario
    return f"{spec.name} ({scenario}): {what}"


def study_line(result) -> Figure:
    """Headline measure against the one grid parameter, markers coloured by the binding
    constraint; for DLCC studies a second panel with each constraint's own capacity; points
    not computed marked on the axis."""
    x = np.array([p.numbers[0] for p in result.points])
    y = result.values()
    capacity = result.spec.compute == "capacity"
    figure, axes = plt.subplots(2 if capacity else 1, 1, figsize=(8, 7.5 if capacity else 5),
                                sharex=True, layout="constrained", squeeze=False)
    ax = axes[0, 0]
    # named choices (control laws) have no order: points, not lines between them
    line = "none" if result.spec.parameters[0].choices else "-"
    ax.plot(x, y, ls=line, color="0.3", lw=1.5, zorder=2)
    if capacity:
        bindings = [_binding_text(p.measures.get("limited_by", "")) if p.computed else None
                    for p in result.points]
        for name in dict.fromkeys(b for b in bindings if b is not None):
            mask = np.array([b == name for b in bindings])
            ax.plot(x[mask], y[mask], "o", ms=6, zorder=3, label=_binding_label(name),
                    color=_BINDING_COLOURS.get(name, "tab:gray"))
        below = axes[1, 0]
        for name, marker in zip(result.constraint_names, "sD^v", strict=False):
            below.plot(x, result.values(f"capacity_{name}_kg"), marker=marker, ls=line, ms=5,
                       lw=1, color=_BINDING_COLOURS.get(name, "tab:gray"),
                       label=f"capacity under the {name} bound alone")
        below.plot(x, y, marker="_" if line == "none" else None, ms=18, ls=line,
                   color="0.3", lw=1.5, label="DLCC (the smaller)")
        below.set_ylabel("capacity (kg)")
        below.set_ylim(bottom=0.0)
        below.grid(alpha=0.3)
        below.legend(fontsize=8)
    else:
        ax.plot(x, y, "o", ms=5, color="tab:blue")
    failed = np.array([not p.computed for p in result.points])
    if np.any(failed):
        for row in axes[:, 0]:
            row.plot(x[failed], np.zeros(int(failed.sum())), "x", color="k", ms=8, zorder=4,
                     clip_on=False, label="not computed (" + ", ".join(sorted(
                         {p.status.value for p in result.points if not p.computed})) + ")")
    nominal = result.summary()["nominal"]
    if nominal is not None:
        ax.axhline(nominal, color="k", lw=0.8, ls=":", label=f"nominal {nominal:.4g}")
    axes[-1, 0].set_xlabel(_axis_label(result.spec.parameters[0]))
    choices = result.spec.parameters[0].choices
    if choices:  # a grid over named choices (control laws): the names on the axis
        axes[-1, 0].set_xticks(range(len(choices)), choices)
    ax.set_ylabel(_MEASURE_LABELS[result.measure])
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(_study_title(result, f"{_MEASURE_LABELS[result.measure]} against "
                              f"{result.spec.parameters[0].name}"), fontsize=10)
    return figure


def _axis_label(parameter) -> str:
    spread = {"factor": " (factor on nominal)", "offset": " (offset)"}
    return parameter.name + spread.get(parameter.spread, "")


def study_map(result) -> Figure:
    """Headline measure over two grid parameters: heat map with contour lines, points that
    were not computed (unreachable, invalid) shaded and hatched."""
    xs = np.array(sorted({p.numbers[0] for p in result.points}))
    ys = np.array(sorted({p.numbers[1] for p in result.points}))
    grid = np.full((len(ys), len(xs)), np.nan)
    failed = np.zeros_like(grid, dtype=bool)
    values = result.values()
    for point, value in zip(result.points, values, strict=True):
        i, j = np.searchsorted(ys, point.numbers[1]), np.searchsorted(xs, point.numbers[0])
        grid[i, j] = value
        failed[i, j] = not point.computed
    figure, ax = plt.subplots(figsize=(8, 6), layout="constrained")
    mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(grid), shading="nearest", cmap="viridis")
    figure.colorbar(mesh, ax=ax, label=_MEASURE_LABELS[result.measure])
    finite = np.isfinite(grid)
    if finite.sum() >= 4 and len(xs) > 1 and len(ys) > 1 and np.ptp(grid[finite]) > 0:
        contours = ax.contour(xs, ys, np.ma.masked_invalid(grid), levels=8, colors="white",
                              linewidths=0.8)
        ax.clabel(contours, fontsize=7, fmt="%.3g")
    if np.any(failed):
        from matplotlib.patches import Rectangle

        x_edges, y_edges = _cell_edges(xs), _cell_edges(ys)
        for i, j in zip(*np.nonzero(failed), strict=True):
            ax.add_patch(Rectangle((x_edges[j], y_edges[i]), x_edges[j + 1] - x_edges[j],
                                   y_edges[i + 1] - y_edges[i], facecolor="0.8",
                                   edgecolor="0.45", hatch="//", lw=0.5))
        statuses = sorted({p.status.value for p in result.points if not p.computed})
        ax.add_patch(Rectangle((0, 0), 0, 0, facecolor="0.8", edgecolor="0.45", hatch="//",
                               label="not computed: " + ", ".join(statuses)))
    nominal = result.nominal
    if nominal is not None and np.all(np.isfinite(nominal.numbers[:2])):
        ax.plot(*nominal.numbers[:2], "*", color="white", mec="k", ms=14,
                label="nominal (the base scenario)")
    ax.legend(fontsize=8, loc="upper right", framealpha=0.9)
    ax.set_xlabel(_axis_label(result.spec.parameters[0]))
    ax.set_ylabel(_axis_label(result.spec.parameters[-1]) if len(result.spec.parameters) > 1
                  else result.spec.columns()[1])
    ax.set_title(_study_title(result, _MEASURE_LABELS[result.measure]), fontsize=10)
    return figure


def _cell_edges(centres: np.ndarray) -> np.ndarray:
    """Edges of the cells around sorted centres (half way between neighbours)."""
    if len(centres) == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    middle = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - middle[0]], middle, [2 * centres[-1] - middle[-1]]])


def study_histogram(result) -> Figure:
    """Monte Carlo: histogram of the headline measure, its cumulative distribution, the
    5 % quantile and the nominal value marked."""
    values = result.values()
    values = values[np.isfinite(values)]
    summary = result.summary()
    figure, ax = plt.subplots(figsize=(8, 5), layout="constrained")
    label = _MEASURE_LABELS[result.measure]
    if values.size:
        ax.hist(values, bins=min(40, max(8, values.size // 8)), color="tab:blue", alpha=0.6,
                label=f"{values.size} samples")
        cdf = ax.twinx()
        ordered = np.sort(values)
        cdf.step(ordered, np.arange(1, ordered.size + 1) / ordered.size, where="post",
                 color="k", lw=1.2, label="cumulative share")
        cdf.set_ylim(0.0, 1.02)
        cdf.set_ylabel("share of samples at or below")
        stats = summary[result.measure]
        ax.axvline(stats["q05"], color="tab:red", ls="--",
                   label=f"5 % quantile {stats['q05']:.4g}")
        ax.axvline(stats["q50"], color="tab:orange", ls="-.",
                   label=f"median {stats['q50']:.4g}")
    if summary["nominal"] is not None:
        ax.axvline(summary["nominal"], color="k", ls=":", label=f"nominal {summary['nominal']:.4g}")
    ax.set_xlabel(label)
    ax.set_ylabel("samples")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    invalid = sum(not p.computed for p in result.points)
    extra = f"; {invalid} not computed" if invalid else ""
    ax.set_title(_study_title(result, f"{label} over {len(result.points)} samples{extra}"),
                 fontsize=10)
    return figure


def study_tornado(result, top: int = 20) -> Figure:
    """Sensitivity: the low and high outcome of each parameter as bars from the nominal,
    largest effect on top (at most `top` parameters)."""
    summary = result.summary()
    nominal = summary["nominal"] or 0.0
    rows = [r for r in summary["ranking"] if r["effect"] is not None][:top][::-1]
    figure, ax = plt.subplots(figsize=(8, 1.2 + 0.32 * max(len(rows), 1)),
                              layout="constrained")
    for i, row in enumerate(rows):
        for side, colour in (("low", "tab:blue"), ("high", "tab:red")):
            if row[side] is not None:
                ax.barh(i, row[side] - nominal, left=nominal, color=colour, alpha=0.8,
                        label=f"{side} value" if i == 0 else None)
    ax.set_yticks(range(len(rows)), [r["parameter"] for r in rows], fontsize=8)
    ax.axvline(nominal, color="k", lw=1)
    ax.set_xlabel(_MEASURE_LABELS[result.measure])
    ax.legend(title="each parameter alone at its", fontsize=8, title_fontsize=8,
              loc="lower right")
    ax.grid(alpha=0.3, axis="x")
    ax.set_title(_study_title(result, f"sensitivity of the {_MEASURE_LABELS[result.measure]}, "
                              f"nominal {nominal:.4g}"), fontsize=10)
    return figure


def close(figure: Figure) -> None:
    plt.close(figure)


PLOTTABLE = 1e300  # larger magnitudes overflow matplotlib's tick and transform arithmetic


def check_plottable(figure: Figure) -> Figure:
    """A figure whose every 2-D axis has finite limits within +-PLOTTABLE: limits made
    non-finite by the data (a NaN or inf bound) are rescaled to the finite data; a figure
    whose data lie beyond the plottable range is a ValueError naming the axis (dlcc.io.output
    turns it into a FigureWarning: the results stay complete)."""
    for ax in figure.axes:
        if ax.name != "rectilinear":
            continue
        for axis, get, autoscale in (("x", ax.get_xlim, ax.autoscale),
                                     ("y", ax.get_ylim, ax.autoscale)):
            limits = np.asarray(get(), dtype=float)
            if not np.all(np.isfinite(limits)):
                ax.relim()
                autoscale(enable=True, axis=axis)
                limits = np.asarray(get(), dtype=float)
            if not np.all(np.isfinite(limits)) or np.max(np.abs(limits)) > PLOTTABLE or \
                    not np.isfinite(limits[1] - limits[0]):
                raise ValueError(f"the {axis} axis of '{ax.get_title() or ax.get_xlabel()}' "
                                 f"spans {limits[0]:.3g} to {limits[1]:.3g}: beyond the "
                                 f"plottable range (+-{PLOTTABLE:g})")
    return figure



_OUTCOME_COLOURS = {None: "tab:green", "refused": "0.55", **_BINDING_COLOURS}


def threshold_figure(result) -> Figure:
    """A threshold search: each evaluation's max error over the error bound and max torque
    ratio against the parameter (top; refused values shaded), and the evaluations in order,
    coloured by what failed (bottom); the threshold marked."""
    points = sorted(result.evaluations, key=lambda p: p.value)
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True,
                                         layout="constrained", height_ratios=(3, 2))
    simulated = [p for p in points if p.evaluation is not None]
    if simulated:
        x = np.array([p.value for p in simulated])
        error = np.array([p.evaluation.max_error_m for p in simulated])
        ratio = np.array([p.evaluation.max_torque_ratio for p in simulated])
        top.plot(x, error / result.error_bound_m, ".-", color="tab:blue",
                 label=f"max error / error bound ({1e3 * result.error_bound_m:g} mm)")
        ratio = np.minimum(ratio, 1e3)
        top.plot(x, ratio, ".-", color="tab:red", label="max torque ratio")
        used = np.concatenate([error / result.error_bound_m, ratio])
        used = used[np.isfinite(used) & (used > 0)]
        if used.size and used.max() > 20 * used.min():
            top.set_yscale("log")
        else:
            top.set_ylim(0.0, max(1.2, 1.1 * used.max(initial=0.0)))
    top.axhline(1.0, color="k", lw=0.8, ls=":", label="bound")
    refused = [p for p in points if p.evaluation is None]
    if refused:
        rule = refused[0].reason.rsplit(": ", 1)[-1]
        top.axvspan(refused[0].value, refused[-1].value, color="0.85", zorder=0,
                    label="refused: " + (rule[:70] + "..." if len(rule) > 70 else rule))
    top.set_ylabel("use of the bound (passes <= 1)")
    top.grid(alpha=0.3)
    top.legend(fontsize=8)
    for order, point in enumerate(result.evaluations, start=1):
        bottom.plot(point.value, order, "o", ms=7,
                    color=_OUTCOME_COLOURS.get(point.binding, "tab:gray"))
    for name in dict.fromkeys(p.binding for p in result.evaluations):
        bottom.plot([], [], "o", color=_OUTCOME_COLOURS.get(name, "tab:gray"),
                    label="passes" if name is None else f"fails: {name}")
    if result.threshold is not None:
        for ax in (top, bottom):
            ax.axvline(result.threshold, color="tab:green", lw=1.2, ls="--")
        bottom.plot([], [], "--", color="tab:green", label=f"threshold {result.threshold:.4g}")
    bottom.set_ylabel("evaluation (in order)")
    bottom.yaxis.set_major_locator(MaxNLocator(integer=True))
    bottom.invert_yaxis()
    bottom.grid(alpha=0.3)
    bottom.legend(fontsize=8)
    spread = " (factor on nominal)" if result.spread == "factor" else ""
    bottom.set_xlabel(" = ".join(result.paths) + spread)
    top.set_title(f"{result.scenario}: smallest value at which {result.payload_kg:g} kg passes "
                  f"({result.status})", fontsize=10)
    return figure


def motor_sizing_figure(result) -> Figure:
    """Motor sizing per joint: the factor each joint's motor alone needs for the target
    (bars; hatched to the top where it cannot alone), the physically derived factor (markers)
    and the common factor (line); and the DLCC each joint gains with its motor times
    gain_factor (bars coloured by what limits the DLCC then)."""
    from matplotlib.patches import Patch

    dof = len(result.per_joint)
    joints = np.arange(1, dof + 1)
    figure, (need, gain) = plt.subplots(1, 2, figsize=(11, 4.8), layout="constrained")
    physical = np.array(result.physical.required)
    shown = [v for v in (result.factor, *result.joint_factors, *physical, 1.0)
             if v is not None and np.isfinite(v)]
    top = 1.35 * max(shown)
    for j, part in zip(joints, result.per_joint, strict=True):
        if part.threshold is None:
            need.bar(j, top, color="none", edgecolor="0.75", hatch="//")
            need.text(j, 0.95 * top, "not\nalone", ha="center", va="top", fontsize=7,
                      backgroundcolor="white")
        else:
            need.bar(j, part.threshold, color="tab:blue", alpha=0.8)
            text = (f"<= {part.threshold:.3g}" if part.status == "passes-at-low"
                    else f"{part.threshold:.3f}")
            need.text(j, part.threshold, text, ha="left", va="bottom", fontsize=8)
    need.plot(joints, np.minimum(physical, top), "D", color="k", ms=6, zorder=4)
    if result.factor is not None:
        need.axhline(result.factor, color="tab:red", lw=1.5)
    need.axhline(1.0, color="k", lw=0.8, ls=":")
    handles = [Patch(color="tab:blue", alpha=0.8, label="this joint alone (others nominal)"),
               Patch(facecolor="none", edgecolor="0.75", hatch="//",
                     label="not reachable by this joint alone"),
               plt.Line2D([], [], marker="D", color="k", ls="none",
                          label="max commanded / available torque (unsaturated run)"),
               plt.Line2D([], [], color="k", lw=0.8, ls=":", label="nominal motor")]
    if result.factor is not None:
        handles.insert(0, plt.Line2D([], [], color="tab:red", lw=1.5,
                                     label=f"common factor, all joints: {result.factor:.3f}"))
    need.legend(handles=handles, fontsize=7, loc="upper left")
    need.set_xticks(joints)
    need.set_xlabel("joint")
    what = "Us and ws" if result.scale_speed else "Us (ws fixed)"
    need.set_ylabel(f"factor on {what} to carry {result.target_kg:g} kg")
    need.set_ylim(0.0, top * 1.6)  # room for the legend above the bars
    need.grid(alpha=0.3, axis="y")
    gains = np.array([np.nan if g is None else g for g in result.dlcc_gain_kg])
    colours = [_BINDING_COLOURS.get(_binding_text(g.limited_by), "tab:gray")
               for g in result.gained]
    gain.bar(joints, np.nan_to_num(gains), color=colours)
    for j, value in zip(joints, gains, strict=True):
        gain.text(j, max(np.nan_to_num(value), 0.0), "?" if np.isnan(value) else
                  f"{value:+.3f}", ha="center", va="bottom", fontsize=8)
    nominal = result.nominal.dlcc_kg
    needed = result.target_kg - nominal
    drawn = needed <= 2.0 * max(np.nanmax(gains, initial=0.0), 0.0)  # else it flattens the bars
    if drawn:
        gain.axhline(needed, color="k", ls="--", lw=1)
    gain.axhline(0.0, color="k", lw=0.8)
    handles = [Patch(color=_BINDING_COLOURS.get(name, "tab:gray"),
                     label=_binding_label(name) + " then")
               for name in dict.fromkeys(_binding_text(g.limited_by) for g in result.gained)]
    handles.append(plt.Line2D([], [], color="k", ls="--" if drawn else "none", lw=1,
                              label=f"needed for the target: {needed:+.3g} kg"
                              + ("" if drawn else " (off scale)")))
    gain.legend(handles=handles, fontsize=7, loc="upper right")
    gain.set_xticks(joints)
    gain.set_xlabel(f"joint whose motor alone is scaled by {result.gain_factor:g}")
    gain.set_ylabel("DLCC gained (kg)")
    gain.margins(y=0.2)
    gain.grid(alpha=0.3, axis="y")
    figure.suptitle(f"{result.scenario}: motor sizing for {result.target_kg:g} kg (nominal "
                    f"DLCC {nominal:.3f} kg, {_binding_label(result.nominal.limited_by)})",
                    fontsize=10)
    return figure


def controllers_figure(result) -> Figure:
    """The DLCC by control law: each constraint's capacity as a bar (hatched where the search
    stopped at its ceiling, so the capacity is at least that), the DLCC written beside."""
    laws = list(result.laws)
    names = [p.constraint for p in result.capacities[0].constraints] if laws else []
    height = 0.8 / max(len(names), 1)
    figure, ax = plt.subplots(figsize=(8.5, 1.2 + 0.75 * len(laws)), layout="constrained")
    ceiling = max((c.ceiling_kg for c in result.capacities), default=1.0)
    for k, name in enumerate(names):
        for i, found in enumerate(result.capacities):
            part = found.capacity_under(name)
            value = part.capacity_kg or 0.0
            above = part.status == "above-ceiling"
            ax.barh(i + (k - (len(names) - 1) / 2) * height, value, height=height * 0.92,
                    color=COLOURS[k % len(COLOURS)], hatch="//" if above else None,
                    edgecolor="white" if above else None,
                    label=f"under the {name} bound" if i == 0 else None)
    for i, found in enumerate(result.capacities):
        text = ("?" if found.dlcc_kg is None else
                f"DLCC {'>= ' if not found.limited_by else ''}{found.dlcc_kg:.3g} kg"
                f" ({_binding_text(found.limited_by) or 'ceiling'})")
        ax.text(ceiling * 1.02, i, text, va="center", fontsize=9)
    ax.axvline(ceiling, color="0.4", ls=":", lw=1, label=f"search ceiling {ceiling:g} kg")
    ax.set_yticks(range(len(laws)), laws)
    ax.invert_yaxis()
    ax.set_xlim(0.0, ceiling * 1.45)
    ax.set_xlabel("payload capacity (kg); hatched: at least this (the search ceiling)")
    ax.grid(axis="x", alpha=0.3)
    figure.legend(fontsize=8, loc="outside lower center", ncols=len(names) + 1)
    ax.set_title(f"{result.scenario}: dynamic load carrying capacity by control law")
    return figure


def _optimal_title(result, what: str) -> str:
    best = result.best
    answer = (f"{best.payload_kg:.4g} kg in {best.duration_s:.4g} s" if best.solved
              else f"{best.status} (IPOPT: {best.solver_status})")
    return f"{result.scenario}: {what} (optimal, N = {best.intervals}: {answer})"


def optimal_joints(result) -> Figure:
    """The optimal joint paths (rad) beside the scenario's own motion, the shooting nodes
    marked."""
    best = result.best
    figure = _angle_grid(_optimal_title(result, "joint angles"), [
        (result.reference_t, result.reference_q, {"color": "0.35", "ls": "--", "lw": 1.0},
         "scenario's motion"),
        (best.t, best.q, {"color": COLOURS[0]}, "optimal"),
        (best.t_nodes, best.q_nodes, {"color": COLOURS[0], "ls": "", "marker": "o", "ms": 2.5},
         "shooting nodes")])
    return figure


BINDING_SHARE = 0.01  # a torque within this share of Us of its bound is drawn as binding


def optimal_torques(result) -> Figure:
    """The optimal torques (N m) against their speed-dependent bounds; shaded over every
    interval in which a torque reaches its bound (within BINDING_SHARE of the stall torque)."""
    best = result.best
    dof = best.u.shape[1]
    interval = np.clip(np.searchsorted(best.t_nodes, best.t, side="right") - 1, 0,
                       best.intervals - 1)
    figure, axes = _grid(_optimal_title(result, "torques and motor bounds"), dof)
    for j, ax in enumerate(axes):
        ax.plot(best.t, best.u[:, j], color=COLOURS[0], lw=1.2, label="optimal U")
        ax.plot(best.t, best.u_max[:, j], color="r", ls=":", lw=1.0, label="U_max(w)")
        ax.plot(best.t, best.u_min[:, j], color="r", ls="-.", lw=1.0, label="U_min(w)")
        stall = 0.5 * (best.u_max[0, j] - best.u_min[0, j])  # Us: the band is 2 Us wide
        close = ((best.u_max[:, j] - best.u[:, j] < BINDING_SHARE * stall)
                 | (best.u[:, j] - best.u_min[:, j] < BINDING_SHARE * stall))
        riding = np.isin(interval, interval[close])
        if riding.any():
            ax.fill_between(best.t, 0.0, 1.0, where=riding, transform=ax.get_xaxis_transform(),
                            color="r", alpha=0.15, lw=0, step="mid", label="at its bound")
        ax.set_ylabel(f"U{j + 1} (N m)")
        ax.grid(alpha=0.3)
    _finish_grid(figure, axes)
    return figure


def optimal_convergence(result) -> Figure:
    """The optimum (payload in kg, or duration in s) against the number of intervals, with
    the inverse-dynamics capacity of the scenario's motion and the holding capacities."""
    figure, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
    payload = result.objective == "payload"
    solved = [s for s in result.solutions if s.solved]
    if solved:
        ax.plot([s.intervals for s in solved],
                [s.payload_kg if payload else s.duration_s for s in solved], "o-",
                label="optimal " + ("payload" if payload else "duration"))
    for s in result.solutions:
        if not s.solved:
            ax.axvline(s.intervals, color="0.5", ls=":", lw=1)
            ax.text(s.intervals, 0.5, f" {s.status}", transform=ax.get_xaxis_transform(),
                    rotation=90, fontsize=8, va="center")
    if payload:
        for capacity, style, name in ((result.inverse_dynamics, "--",
                                       "inverse-dynamics capacity of the scenario's motion"),
                                      (result.holding_start, ":", "holding capacity at start"),
                                      (result.holding_goal, "-.", "holding capacity at goal")):
            value = capacity.payload_kg
            if value is not None and np.isfinite(value):
                ax.axhline(value, color="0.3", ls=style, lw=1,
                           label=f"{name}: {value:.4g} kg")
    ax.set_xscale("log", base=2)
    ax.set_xticks([s.intervals for s in result.solutions],
                  [str(s.intervals) for s in result.solutions])
    ax.set_xlabel("shooting intervals N")
    ax.set_ylabel("payload (kg)" if payload else "duration (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{result.scenario}: optimal-control {'DLCC' if payload else 'minimum time'}"
                 f" against N ({result.path} path)", fontsize=10)
    return figure
