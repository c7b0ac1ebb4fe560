"""Figures of the DLCC by control law and of optimal-control results."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from dlcc.outcomes import RunStatus, SearchStatus
from dlcc.plots.common import (
    COLOURS,
    _angle_grid,
    _grid,
    _plain_log_ticks,
    constraint_text,
)

CONSTRAINT_MARKERS = {"error": ("o", "tab:blue"), "torque": ("s", "tab:orange")}
ZERO_STUB = 0.08  # the width of the payload-0 stub of a log capacity axis, beside the axis


def _diverged(found) -> bool:
    """Whether the closed loop diverged at every payload a search evaluated."""
    return bool(found.evaluations) and all(e.status != RunStatus.OK for e in found.evaluations)


def _at_least(found) -> str:
    """">= " for a search whose every bound held up to its ceiling, else ""."""
    return ">= " if found.status == SearchStatus.ABOVE_CEILING else ""


def _law_text(found) -> str:
    """A law's answer in words: its DLCC as the CLI rounds it, what binds and where."""
    if found.dlcc_kg is None:
        return "DLCC unknown (interrupted)"
    if _diverged(found):
        return (f"DLCC {found.dlcc_kg:.3f} kg: the closed loop diverged at every payload "
                f"evaluated ({len(found.evaluations)})")
    if not found.limited_by:
        return f"DLCC >= {found.dlcc_kg:.3f} kg: no bound broken below the search ceiling"
    binding = found.binding
    text = f"DLCC {found.dlcc_kg:.3f} kg: {constraint_text(found.limited_by)} bound"
    if binding.joint is not None:
        text += f", joint {binding.joint} at t = {binding.time_s:.3f} s"
    diverged = sum(e.status != RunStatus.OK for e in found.evaluations)
    if diverged:
        text += f" ({diverged} of {len(found.evaluations)} runs diverged)"
    return text


def controllers_figure(result, ax=None) -> Figure:
    """The DLCC by control law, one row per law: each constraint's capacity as a marker (a
    right-pointing triangle at the search ceiling where it held up to it), the DLCC as a bar
    to a black diamond, a law whose closed loop diverged at every payload as a hatched row
    saying so, and beside each row its DLCC and what binds (constraint, joint, time). The
    capacity axis is logarithmic where the capacities lie more than LOG_SPAN apart (0 then on a
    stub left of a break); the optimal bound for exact tracking as a dashed line where the
    result has one (ControllersResult.with_optimal_bound; named by its bound_name and
    bound_caveat). `ax`: an axes to draw into (its figure is
    returned; the answers are then written right of it, and a log axis that would need the
    payload-0 stub is linear instead)."""
    from dlcc.plots.capacity import LOG_SPAN

    laws = list(result.laws)
    found_all = list(result.capacities)
    ceiling = max((c.ceiling_kg for c in found_all), default=1.0)
    bound = getattr(result, "optimal_bound_kg", None)
    bound_name = getattr(result, "bound_name", "optimal-control bound")
    values = [p.capacity_kg for c in found_all for p in c.constraints
              if p.capacity_kg is not None] + [c.dlcc_kg for c in found_all
                                                 if c.dlcc_kg is not None]
    values += [] if bound is None else [bound]
    positive = [v for v in values if v > 0.0]
    log = bool(positive) and max(positive) / min(positive) > LOG_SPAN
    zero = log and any(v <= 0.0 for v in values)
    stub = words = None
    if ax is not None:
        figure = ax.figure
        log, zero = log and not zero, False
    else:
        figure = plt.figure(figsize=(11, 1.6 + 0.62 * max(len(laws), 1)),
                            layout="constrained")
        widths = ((ZERO_STUB,) if zero else ()) + (1.0, 0.62)
        grid = figure.add_gridspec(1, len(widths), width_ratios=widths)
        ax = figure.add_subplot(grid[0, 1 if zero else 0])
        stub = figure.add_subplot(grid[0, 0], sharey=ax) if zero else None
        words = figure.add_subplot(grid[0, -1], sharey=ax)
        words.set_label("answers")
        words.axis("off")
        words.set_xlim(0.0, 1.0)
    ax.set_label("capacities")
    rows = np.arange(len(laws))
    if log:
        ax.set_xscale("log")
        _plain_log_ticks(ax.xaxis)
        ax.set_xlim(min(positive) / 1.6, 1.6 * max(max(positive), ceiling))
    else:
        top = max(max(values, default=1.0), ceiling)
        ax.set_xlim(-0.02 * top, 1.08 * top)  # a margin: markers at 0 clear the axis
    start = ax.get_xlim()[0]

    def on(value: float):
        return stub if (stub is not None and value <= 0.0) else ax

    seen = set()
    for i, found in enumerate(found_all):
        diverged = _diverged(found)
        if diverged:
            for target in (ax, stub):
                if target is not None:
                    target.axhspan(i - 0.4, i + 0.4, facecolor="0.92", edgecolor="0.6",
                                   hatch="xx", lw=0.0, zorder=0)
        if found.dlcc_kg is not None:
            if found.dlcc_kg > 0.0:
                ax.plot([start, found.dlcc_kg], [i, i], color="0.25", lw=5,
                        solid_capstyle="butt", alpha=0.35, zorder=1)
            on(found.dlcc_kg).plot([found.dlcc_kg], [i], "D", color="k", ms=8, zorder=4,
                                   clip_on=False, gid="dlcc",
                                   label=None if "dlcc" in seen else "DLCC")
            seen.add("dlcc")
        for k, part in enumerate(found.constraints):
            if part.capacity_kg is None:
                continue
            marker, colour = CONSTRAINT_MARKERS.get(part.constraint,
                                                    ("^", COLOURS[(k + 2) % len(COLOURS)]))
            above = part.status == SearchStatus.ABOVE_CEILING
            offset = (k - (len(found.constraints) - 1) / 2) * 0.22
            key = (part.constraint, above)
            label = (f"{part.constraint} bound held up to the ceiling (capacity at least this)"
                     if above else f"capacity under the {part.constraint} bound")
            on(part.capacity_kg).plot(
                [part.capacity_kg], [i + offset], ">" if above else marker, ms=8,
                mfc="white" if above else colour, mec=colour, mew=1.5, zorder=3, clip_on=False,
                gid=f"capacity {part.constraint}", label=None if key in seen else label)
            seen.add(key)
        style = {"va": "center", "fontsize": 8.5, "color": "tab:red" if diverged else "0.1"}
        if words is not None:
            words.text(0.0, i, _law_text(found), **style)
        else:
            ax.annotate(_law_text(found), (1.02, i), xycoords=("axes fraction", "data"),
                        **style)
    ax.axvline(ceiling, color="0.4", ls=":", lw=1.2, label=f"search ceiling {ceiling:g} kg")
    if bound is not None:  # what a motion held at rest at the exact end poses can carry
        ax.axvline(bound, color="tab:green", ls="--", lw=1.8, gid="optimal bound",
                   label=f"{bound_name} {bound:.3f} kg (dlcc optimal-capacity)")
    labels = [f"{law}\n(diverged)" if _diverged(found) else law
              for law, found in zip(laws, found_all, strict=True)]
    ax.set_yticks(rows, labels)
    ax.set_ylim(len(laws) - 0.5, -0.5)
    ax.set_xlabel("payload capacity (kg)" + ("; logarithmic: the capacities lie more than "
                                             f"{LOG_SPAN:g} times apart" if log else ""))
    ax.grid(axis="x", alpha=0.3, which="both" if log else "major")
    if stub is not None:
        stub.set_xlim(-1.0, 1.0)
        stub.set_xticks([0.0], ["0"])
        stub.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="y", which="both", left=False, labelleft=False)
        stub.spines["right"].set_visible(False)
        ax.spines["left"].set_visible(False)
    handles, names = ax.get_legend_handles_labels()
    if stub is not None:
        more, extra = stub.get_legend_handles_labels()
        handles, names = handles + [h for h, n in zip(more, extra, strict=True)
                                    if n not in names], names + [n for n in extra
                                                                 if n not in names]
    order = sorted(range(len(names)), key=lambda n: (
        not names[n].startswith("DLCC"), names[n].startswith("search ceiling"), names[n]))
    legend = {"fontsize": 8, "ncols": 2}
    if words is None:  # a given axes: its own legend, below it
        ax.legend([handles[n] for n in order], [names[n] for n in order], loc="upper center",
                  bbox_to_anchor=(0.5, -0.3), **legend)
    else:
        figure.legend([handles[n] for n in order], [names[n] for n in order],
                      loc="outside lower center", **legend)
    dlccs = {c.dlcc_kg for c in found_all if c.dlcc_kg is not None}
    best = result.best
    answer = ("" if best is None else
              f"; every law {_at_least(found_all[0])}{dlccs.pop():.3f} kg" if len(dlccs) == 1
              else f"; largest DLCC: {best} ({_at_least(result.capacity_of(best))}"
                   f"{result.capacity_of(best).dlcc_kg:.3f} kg)")
    if bound is None:
        second = ("no optimal-control bound in this result: dlcc controllers --optimal-bound "
                  "or dlcc optimal-capacity gives it")
    else:
        carried = None if best is None else result.capacity_of(best).dlcc_kg
        share = ("" if not carried or not bound else
                 f"; the best law carries {100 * carried / bound:.0f} % of it")
        caveat = getattr(result, "bound_caveat", None)
        second = f"{bound_name} {bound:.3f} kg{share}" + (f"; {caveat}" if caveat else "")
    (figure.suptitle if words is not None else ax.set_title)(
        f"{result.scenario}: dynamic load carrying capacity by control law{answer}\n({second})",
        fontsize=10)
    return figure


TRANSCRIPTION_NAMES = {"hermite-simpson": "Hermite-Simpson collocation",
                       "collocation": "constant-acceleration collocation",
                       "shooting": "multiple shooting"}


def transcription_text(solution) -> str:
    """How a solve was transcribed, for people: "Hermite-Simpson collocation", "multiple
    shooting (2 RK4 steps per interval)"."""
    name = TRANSCRIPTION_NAMES.get(solution.transcription, solution.transcription)
    if solution.transcription == "shooting" and solution.rk4_steps:
        name += f" ({solution.rk4_steps} RK4 steps per interval)"
    return name


def _optimal_title(result, what: str) -> str:
    best = result.best
    answer = (f"{best.payload_kg:.4g} kg in {best.duration_s:.4g} s" if best.solved
              else f"{best.status} (IPOPT: {best.solver_status})")
    return (f"{result.scenario}: {what} (optimal, {transcription_text(best)}, "
            f"N = {best.intervals}: {answer})")


def optimal_joints(result, figure=None) -> Figure:
    """The optimal joint paths (rad) beside the scenario's own motion, the transcription's
    nodes marked (shooting nodes, or the collocation mesh's interval ends)."""
    best = result.best
    nodes = ("shooting nodes" if best.transcription == "shooting"
             else "collocation nodes (interval ends)")
    figure = _angle_grid(_optimal_title(result, "joint angles"), [
        (result.reference_t, result.reference_q, {"color": "0.35", "ls": "--", "lw": 1.0},
         "scenario's motion"),
        (best.t, best.q, {"color": COLOURS[0]}, "optimal"),
        (best.t_nodes, best.q_nodes, {"color": COLOURS[0], "ls": "", "marker": "o", "ms": 2.5},
         nodes)], figure)
    return figure


BINDING_SHARE = 0.01  # a torque within this share of Us of its bound is drawn as binding


def _spans_s(t: np.ndarray, mask: np.ndarray) -> float:
    """The time (s) a sampled mask is true, each sample weighing half its two gaps."""
    if t.size < 2:
        return 0.0
    weights = np.zeros_like(t)
    gaps = np.diff(t)
    weights[:-1] += 0.5 * gaps
    weights[1:] += 0.5 * gaps
    return float(weights[mask].sum())


def optimal_torques(result, figure=None) -> Figure:
    """The optimal torques as a share of their speed-dependent bounds, U / U_max(w) (and
    U / |U_min(w)| below zero), so the bounds lie at +1 and -1; shaded over every interval in
    which a torque reaches its bound (within BINDING_SHARE of the stall torque), the bound
    that binds drawn thick where the torque rides it (U_max red at +1, U_min purple at -1),
    each panel writing how long its joint rides each bound, and the largest torque beyond
    its bound between the nodes (the continuous check) marked."""
    from matplotlib.lines import Line2D

    from dlcc.plots.simulation import torque_use

    best = result.best
    dof = best.u.shape[1]
    interval = np.clip(np.searchsorted(best.t_nodes, best.t, side="right") - 1, 0,
                       best.intervals - 1)
    figure, axes = _grid(_optimal_title(result, "torque / available torque"), dof, figure)
    use = torque_use(best.u, best.u_min, best.u_max)
    for j, ax in enumerate(axes):
        ax.plot(best.t, use[:, j], color=COLOURS[0], lw=1.2)
        ax.axhline(1.0, color="r", ls=":", lw=1.0)
        ax.axhline(-1.0, color="r", ls="-.", lw=1.0)
        stall = 0.5 * (best.u_max[0, j] - best.u_min[0, j])  # Us: the band is 2 Us wide
        upper = best.u_max[:, j] - best.u[:, j] < BINDING_SHARE * stall
        lower = best.u[:, j] - best.u_min[:, j] < BINDING_SHARE * stall
        riding = np.isin(interval, interval[upper | lower])
        if riding.any():
            ax.fill_between(best.t, 0.0, 1.0, where=riding, transform=ax.get_xaxis_transform(),
                            color="r", alpha=0.08, lw=0, step="mid")
        for mask, level, colour, gid in ((upper, 1.0, "tab:red", "binding U_max"),
                                         (lower, -1.0, "tab:purple", "binding U_min")):
            if mask.any():
                ax.plot(best.t, np.where(mask, level, np.nan), color=colour, lw=4.0,
                        alpha=0.85, solid_capstyle="butt", gid=gid)
        duration = best.t[-1] - best.t[0] if best.t.size > 1 else 0.0
        at = _spans_s(best.t, upper | lower)
        share = f"{100 * at / duration:.0f} %" if duration > 0 else "-"
        text = (f"at its bound {share} of the motion: U_max {_spans_s(best.t, upper):.3f} s, "
                f"U_min {_spans_s(best.t, lower):.3f} s")
        if best.bound_excess_joint == j + 1 and best.bound_excess_time_s is not None:
            k = int(np.argmin(np.abs(best.t - best.bound_excess_time_s)))
            ax.plot(best.t[k], use[k, j], "v", color="k", ms=7, zorder=5, gid="excess")
            text += (f"\nlargest excess {best.bound_excess_nm:.3g} N m at "
                     f"t = {best.bound_excess_time_s:.3f} s (between the nodes)")
        ax.text(0.01, 0.03, text, transform=ax.transAxes, fontsize=7, color="0.2",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.0})
        finite = use[np.isfinite(use[:, j]), j]
        low, high = min(-1.0, finite.min(initial=0.0)), max(1.0, finite.max(initial=0.0))
        ax.set_ylim(low - 0.3 * (high - low), high + 0.08 * (high - low))
        ax.set_ylabel(f"joint {j + 1}: U / available")
        ax.grid(alpha=0.3)
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    handles = [Line2D([], [], color=COLOURS[0], lw=1.2, label="optimal U / available"),
               Line2D([], [], color="r", ls=":", label="U_max(w): +1"),
               Line2D([], [], color="r", ls="-.", label="U_min(w): -1"),
               Line2D([], [], color="tab:red", lw=4, label="binding: riding U_max"),
               Line2D([], [], color="tab:purple", lw=4, label="binding: riding U_min"),
               Line2D([], [], color="r", alpha=0.15, lw=8, label="at its bound (interval)")]
    if best.bound_excess_joint is not None:
        handles.append(Line2D([], [], color="k", marker="v", ls="",
                              label="largest torque beyond its bound between the nodes"))
    figure.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
    return figure


def optimal_convergence(result, ax=None) -> Figure:
    """The optimum (payload in kg, or duration in s) against the number of intervals of the
    mesh refinement, whether it converged and by which transcription, with the
    inverse-dynamics capacity of the scenario's motion and the holding capacities.
    `ax`: an axes to draw into (its figure is returned)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
    figure = ax.figure
    payload = result.objective == "payload"
    solved = [s for s in result.solutions if s.solved]
    if solved:
        ax.plot([s.intervals for s in solved],
                [s.payload_kg if payload else s.duration_s for s in solved], "o-",
                label="optimal " + ("payload" if payload else "duration"))
        for s in solved:  # the values: the refinement's steps are small beside the bounds
            ax.annotate(f"{s.payload_kg if payload else s.duration_s:.5g}",
                        (s.intervals, s.payload_kg if payload else s.duration_s),
                        textcoords="offset points", xytext=(0, 6), ha="center", fontsize=8)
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
    ax.set_xlabel(f"intervals N ({transcription_text(result.best)}; each solve warm started "
                  "from the one before)")
    ax.set_ylabel("payload (kg)" if payload else "duration (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    verdict = (f"converged: the last doubling moved it < {100 * result.mesh_tolerance:g} %"
               if result.converged else f"NOT converged to {100 * result.mesh_tolerance:g} %")
    ax.set_title(f"{result.scenario}: optimal-control {'DLCC' if payload else 'minimum time'}"
                 f" against N ({result.path} path)\n{verdict}", fontsize=10)
    return figure
