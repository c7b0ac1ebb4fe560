"""Figures of a DLCC search (capacity against payload) and of the gain trade-off (Pareto)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from dlcc.outcomes import RunStatus
from dlcc.plots.common import _place_labels, _plain_log_ticks, constraint_text

VIEW_OVER_BOUND = 3.0  # a panel shows its quantity up to this many times its bound


def capacity_view(result) -> tuple[float, float]:
    """The payload range (kg) a capacity figure shows: from 0 to a little beyond the first
    failing payload above the DLCC (or the largest payload evaluated), where the answer is
    decided; payloads beyond it are written, not drawn."""
    payloads = sorted(e.payload_kg for e in result.evaluations)
    if not payloads:
        return 0.0, 1.0
    top = payloads[-1]
    if result.dlcc_kg is not None:
        above = [p for p in payloads if p > result.dlcc_kg]
        top = above[0] if above else max(result.dlcc_kg, payloads[-1])
    top = max(top, 1e-3)
    return 0.0, 1.12 * top


def _capped(ax, x: np.ndarray, y: np.ndarray, cap: float, colour: str, marker: str) -> None:
    """Draw y against x, values above cap drawn at it as upward triangles (off scale)."""
    shown = np.minimum(y, cap)
    ax.plot(x, shown, marker=marker, ms=4, color=colour, lw=1.2)
    over = ~(y <= cap) & (x <= ax.get_xlim()[1])  # NaN counts as over: a run that diverged
    if over.any():
        ax.plot(x[over], np.full(int(over.sum()), cap), "^", color=colour, ms=7, mec="k",
                mew=0.5, label=f"beyond {cap:.3g} (drawn at the top)")


def capacity_curve(result) -> Figure:
    """Max error and max torque ratio against payload (kg), with each bound's value, the DLCC
    and the search ceiling marked, zoomed on the payloads where the answer is decided."""
    evaluations = sorted(result.evaluations, key=lambda e: e.payload_kg)
    payload = np.array([e.payload_kg for e in evaluations])
    error = np.array([e.max_error_m for e in evaluations])
    ratio = np.array([e.max_torque_ratio for e in evaluations])
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True,
                                         layout="constrained")
    low, high = capacity_view(result)
    inside = payload <= high
    for ax in (top, bottom):
        ax.set_xlim(low, high)
    bound_mm = None if result.error_bound_m is None else 1e3 * result.error_bound_m
    seen = 1e3 * error[inside & np.isfinite(error)]
    cap = VIEW_OVER_BOUND * bound_mm if bound_mm else max(seen.max(initial=1.0), 1e-6)
    _capped(top, payload, 1e3 * error, cap, "tab:blue", "o")
    if bound_mm is not None:
        top.axhline(bound_mm, color="r", ls="--", label=f"error bound {bound_mm:g} mm")
    top.set_ylabel("max Cartesian error (mm)")
    top.set_ylim(0.0, 1.05 * max(cap if (1e3 * error[inside] > cap).any() else
                                 seen.max(initial=0.0), bound_mm or 0.0) * 1.1)
    _capped(bottom, payload, ratio, VIEW_OVER_BOUND, "tab:orange", "s")
    bottom.axhline(1.0, color="r", ls="--",
                   label="motor bound 1 (torque = available torque, Eqs. 22-23)")
    seen_ratio = ratio[inside & np.isfinite(ratio)]
    bottom.set_ylim(0.0, 1.1 * min(max(seen_ratio.max(initial=0.0), 1.0), VIEW_OVER_BOUND)
                    * 1.05)
    bottom.set_ylabel("max torque / available torque")
    bottom.set_xlabel("payload (kg)")
    binding = constraint_text(result.limited_by)
    for ax in (top, bottom):
        if result.dlcc_kg is not None:
            ax.axvline(result.dlcc_kg, color="k", ls=":", lw=1.5,
                       label=f"DLCC {'>= ' if not binding else ''}{result.dlcc_kg:.4g} kg "
                             f"({'limited by ' + binding if binding else 'search ceiling'})")
        if result.ceiling_kg <= high:
            ax.axvline(result.ceiling_kg, color="0.4", ls="-.", lw=1.2,
                       label=f"search ceiling {result.ceiling_kg:g} kg")
        else:  # an arrow on the right edge: the ceiling lies further right
            ax.plot(1.0, 0.5, ">", ms=9, color="0.4", transform=ax.transAxes, clip_on=False,
                    label=f"search ceiling {result.ceiling_kg:g} kg (beyond the view)")
        ax.set_xlim(low, high)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    hidden = int((~inside).sum())
    note = f"; {hidden} payload(s) above {high:.3g} kg not shown" if hidden else ""
    top.set_title(f"{result.scenario}: dynamic load carrying capacity{note}", fontsize=11)
    return figure


def pareto(result, ax=None) -> Figure:
    """Max error against max torque ratio over the gain grid, Pareto front and best DLCC.
    `ax`: an axes to draw into (its figure is returned)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 6.5), layout="constrained")
    figure = ax.figure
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
