"""`dlcc tune`: the settings of a control law that maximise the DLCC of a scenario.

Each law's settings (one value shared by every joint, or a rule giving one per joint) are
searched inside a box that keeps the loop meaningful (`tuning_space`). The law plug-in
declares them (dlcc.control.laws: its class's TUNING, a Tunable per setting with its override
path, scale and box; SETTINGS here is read from the registry LAWS, so a law is tunable by
declaring them), and the bounds that depend on the scenario are derived here, once for every
law (`derived_bound`):

- a gain ceiling from the control period T: wn, Lambda and the integral pole at most
  pi / (5 T), a fifth of the Nyquist rate pi / T (ten samples per period of the fastest
  closed-loop mode), and where the scenario delays its commands by d, also at most
  0.2 / d (the delay's phase lag at that frequency under 0.2 rad, about 11 degrees);
- damping ratios in [0.5, 2] (a well-damped loop; below, the overshoot grows past 16 %);
- pid-fl's integral pole p > 0: with wn, zeta > 0 the PID polynomial (s^2 + 2 zeta wn s + wn^2)
  (s + p) is Hurwitz for every p > 0 (Kd Kp > Ki holds), so the box is its stability region;
- sliding mode's switching gain K as a share of each joint's stall torque (1 % to 50 %) and its
  boundary layer phi from the layer's bandwidth b = K / (phi m_j) (1/s; m_j = 1 / the largest
  column sum of |M^-1| over the motion, the coupled arm's effective inertia), kept at most
  1 / (2 T): the law's chattering condition (the largest eigenvalue of T M^-1 diag(K / phi)
  below 1; Gershgorin bounds it by T b) with a factor 2 to spare;
- the adaptation gain gamma from 1e-2 to 1e4 kg^2/J (log scale);
- lqr's and sdre's weights through wn and zeta: R = diag(M^(q_0))^-2 (their default) and
  Q = diag(wn^4, wn^2 (4 zeta^2 - 2)), for which each decoupled joint's Riccati gain is
  exactly FL's Kp = wn^2, Kd = 2 zeta wn, so wn is the loop's bandwidth under the same gain
  ceiling, and zeta in [1/sqrt 2, 2] (Q's velocity weight >= 0; below 1/sqrt 2 every zeta
  gives the same Q). Two numbers rather than 3 dof weights: every point is a loop of stated
  bandwidth and damping, and the search stays as small as the other laws'. The scenario's
  [controller.lqr] / [controller.sdre] must then leave q and r out (a law's
  TUNING_NEEDS_DEFAULT: the keys that would override what the box sets; also pid-fl's ki).

The optimiser is scipy.optimize.differential_evolution on the unit cube mapped to the box
(log scale for rates and gains): the DLCC on its 1 g grid is piecewise constant in the settings,
has a kink where the binding constraint switches from error to torque (often the optimum) and
plateaus at 0 where runs diverge, so gradient and simplex methods (Nelder-Mead, Powell) stall on
flat steps; differential evolution is derivative-free, bounded (it never proposes a point
outside the box), global, deterministic with its seed, and in scipy already (no new
dependency; optuna or nevergrad would add one for the same service at this size: 2-4
dimensions, tens of evaluations). The default settings are its first point where they lie in
the box, so the best it reports is never below the default. Each evaluation is one DLCC
search; every finished point is appended to tune-points.jsonl in the output folder at once,
and `resume` replays the (deterministic) optimiser over the recorded points, computing only
the ones it lacks.

The law settings are reached only through the scenario's override paths (each Tunable's),
not by building the law classes.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from dlcc.analysis.capacity_search import CapacityResult, scenario_capacity
from dlcc.analysis.executors import Executor, ExecutorChoice, make_executor
from dlcc.control.laws import LAWS, Tunable
from dlcc.errors import InputError
from dlcc.io.output import MANIFEST, Figures, write_json, write_result_folder, write_scenario_copy
from dlcc.io.record import RecordSchema
from dlcc.io.rundir import read_result_json
from dlcc.outcomes import SearchStatus, TuneStatus
from dlcc.protocol import ResultView, plotted, reports_progress
from dlcc.provenance import KEYS as PROVENANCE_KEYS
from dlcc.provenance import Provenance
from dlcc.records import json_float
from dlcc.schema import toml_value
from dlcc.simulation.scenario import Scenario, load_scenario

SCHEMA = RecordSchema(
    record="tune.json",
    keys=("scenario", "law", "dlcc_kg", "limited_by", "settings", "parameters", "snippet",
          "default_dlcc_kg", "default_limited_by", "space", "budget", "status", "points",
          *PROVENANCE_KEYS),
    tables=("tune-points.jsonl",), figures=("tune.png",))
POINTS = SCHEMA.tables[0]
DEFAULT_BUDGET = 40  # DLCC searches
GAIN_CEILING_SAMPLES = 5.0  # the fastest mode: at most pi / (5 T) rad/s
DELAY_PHASE_RAD = 0.2  # the command delay's phase lag at the fastest mode, at most
CHATTER_SHARE = 0.5  # the boundary layer's bandwidth K / (phi M^_jj) at most this / T

# The settings each law tunes, by law, from the registry: the law's own declaration (its
# TUNING). The values are shared by every joint, except sliding mode's K (a share of each
# joint's stall torque) and phi (from the layer's bandwidth), which become one value per joint
# (overrides_of).
SETTINGS: dict[str, tuple[Tunable, ...]] = {name: law.TUNING for name, law in LAWS.items()
                                            if law.TUNING}


@dataclass(frozen=True)
class Dimension:
    """One tuned setting: its name, override path, unit, scale and box [low, high]."""

    name: str
    path: str
    unit: str
    scale: str  # "log" or "linear"
    low: float
    high: float
    why: str  # where the bounds come from

    def value(self, u: float) -> float:
        """The setting at u in [0, 1], to 4 significant digits."""
        u = min(max(float(u), 0.0), 1.0)
        if self.scale == "log":
            value = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            value = self.low + u * (self.high - self.low)
        return min(max(float(f"{value:.4g}"), self.low), self.high)

    def unit_of(self, value: float) -> float:
        """u in [0, 1] of a setting's value."""
        if self.scale == "log":
            return (math.log(value) - math.log(self.low)) / (math.log(self.high)
                                                             - math.log(self.low))
        return (value - self.low) / (self.high - self.low)

    def inside(self, value: float) -> bool:
        return self.low <= value <= self.high


@dataclass(frozen=True)
class TunePoint:
    """One evaluated setting: the parameters (by name), the DLCC found and what binds."""

    parameters: dict[str, float]
    dlcc_kg: float | None
    limited_by: tuple[str, ...]
    status: SearchStatus
    self_saturated: bool = False

    def as_dict(self) -> dict:
        return {"parameters": self.parameters, "dlcc_kg": self.dlcc_kg,
                "limited_by": list(self.limited_by), "status": self.status,
                "self_saturated": self.self_saturated}

    @classmethod
    def from_dict(cls, data: dict) -> TunePoint:
        """The point back from its `as_dict` record."""
        return cls(parameters={k: float(v) for k, v in data["parameters"].items()},
                   dlcc_kg=json_float(data["dlcc_kg"]), limited_by=tuple(data["limited_by"]),
                   status=SearchStatus(data["status"]),
                   self_saturated=bool(data.get("self_saturated", False)))


def _gain_ceiling(scenario: Scenario) -> tuple[float, str]:
    """The largest rate (rad/s) a tuned loop may have, and why."""
    period = scenario.control_every * scenario.step
    ceiling = math.pi / (GAIN_CEILING_SAMPLES * period)
    why = f"pi / ({GAIN_CEILING_SAMPLES:g} T), T = {period:g} s"
    delay = scenario.control_delay_samples * scenario.step
    if delay > 0 and DELAY_PHASE_RAD / delay < ceiling:
        ceiling, why = DELAY_PHASE_RAD / delay, f"{DELAY_PHASE_RAD:g} rad / delay {delay:g} s"
    return ceiling, why


def derived_bound(scenario: Scenario, name: str) -> tuple[float, str]:
    """A bound a law's Tunable names, on a scenario, and why: "gain ceiling" (the loop's
    fastest rate, from the control period and the command delay) or "layer ceiling" (sliding
    mode's layer bandwidth, from the chattering condition)."""
    if name == "gain ceiling":
        return _gain_ceiling(scenario)
    if name == "layer ceiling":
        period = scenario.control_every * scenario.step
        return CHATTER_SHARE / period, f"K / (phi M^_jj) <= {CHATTER_SHARE:g} / T"
    raise ValueError(f"no derived bound {name!r}")  # a law declared an unknown bound


def _check_law(law: str) -> None:
    """InputError unless dlcc can tune the law, naming those it can (from the registry)."""
    if law not in SETTINGS:
        raise InputError("command line", "--law", law, f"must be one of {', '.join(SETTINGS)}")


def tuning_space(scenario: Scenario, law: str) -> tuple[Dimension, ...]:
    """The box of a law's settings on a scenario: the law's declared Tunables, their derived
    bounds resolved (see the module's text for each bound)."""
    _check_law(law)
    dims = []
    for t in SETTINGS[law]:
        bounds, why = [], t.why
        for bound in (t.low, t.high):
            if isinstance(bound, str):
                bound, reason = derived_bound(scenario, bound)
                why = why.replace("{ceiling}", reason)
            bounds.append(float(bound))
        dims.append(Dimension(t.name, t.path, t.unit, t.scale, *bounds, why))
    return tuple(dims)


def _require_defaults(scenario: Scenario, law: str) -> None:
    """InputError where the scenario gives a key of [controller.LAW] that the law's tuning box
    needs at its default (TUNING_NEEDS_DEFAULT: it would override what the box sets)."""
    settings = scenario.controller.law_settings(law)
    for key in LAWS[law].TUNING_NEEDS_DEFAULT:
        value = getattr(settings, LAWS[law].Settings.KEYS[key].attribute)
        if value is not None:
            tuned = ", ".join(t.path for t in SETTINGS[law])
            raise InputError(scenario.file, f"controller.{law}.{key}", np.asarray(value).tolist(),
                             f"dlcc tune sets {law} through {tuned} with this key at its "
                             "default; leave it out of the scenario to tune")


def _joint_scales(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's stall torque (N m) and its effective inertia (kg m^2) for sliding mode's
    per-joint K and phi: 1 / max over the motion of sum_i |(M^-1)_ij| (the column sums of
    M^-1 that bound the sampled layer's loop by Gershgorin, as the law's own default layer
    does: dlcc.control.laws.SlidingMode), so that a layer bandwidth K / (phi m_j) <= 1 / (2 T)
    keeps the coupled layer ratio <= 1/2, inside the law's condition."""
    from dlcc.control.laws import LawContext
    from dlcc.simulation.runner import prepare

    prepared = prepare(scenario)
    robot = prepared.robot
    poses = LawContext(model=robot, kp=np.zeros(robot.dof), kd=np.zeros(robot.dof),
                       limits=prepared.limits, q_start=prepared.reference.q[0],
                       control_period=scenario.step, unit_model=lambda: robot,
                       poses=prepared.reference.q).sampled_poses()
    coupling = np.max([np.abs(np.linalg.inv(robot.mass_matrix(q))).sum(axis=0)
                       for q in poses], axis=0)
    return np.asarray(prepared.limits.stall_torque, dtype=float), 1.0 / coupling


def overrides_of(scenario: Scenario, law: str, parameters: dict[str, float]) -> dict:
    """The scenario overrides (path: value) that set a law's parameters."""
    out: dict = {"controller.law": law}
    if law == "adaptive" and scenario.controller.model_payload != "none":
        out["controller.model_payload"] = "none"  # the law estimates the payload itself
    space = {d.name: d for d in tuning_space(scenario, law)}
    if law == "sliding-mode" and parameters:
        stall, inertia = _joint_scales(scenario)
        gain = parameters["switching_share"] * stall
        out[space["lambda"].path] = parameters["lambda"]
        out[space["switching_share"].path] = [float(f"{v:.6g}") for v in gain]
        out[space["layer_bandwidth"].path] = [
            float(f"{v:.6g}") for v in gain / (parameters["layer_bandwidth"] * inertia)]
        return out
    for name, value in parameters.items():
        out[space[name].path] = value
    return out


def default_parameters(scenario: Scenario, law: str) -> dict[str, float] | None:
    """The law's settings as the scenario has them (defaults resolved), where they are
    expressible in the tuning space (one value for every joint); else None."""
    c = scenario.controller
    wn = np.sqrt(c.kp)
    zeta = c.kd / (2.0 * wn)
    if not (np.allclose(wn, wn[0]) and np.allclose(zeta, zeta[0])):
        return None
    values = {"natural_frequency": float(wn[0]), "damping_ratio": float(zeta[0])}
    if law == "pid-fl":
        if c.pid.ki is not None:
            return None
        pole = wn if c.pid.integral_pole is None else np.broadcast_to(c.pid.integral_pole,
                                                                      wn.shape)
        values["integral_pole"] = float(pole[0])
    if law in ("adaptive", "sliding-mode"):  # their defaults are derived from the arm: ask
        from dlcc.simulation.runner import closed_loop_spec, prepare  # the law as built

        built = closed_loop_spec(prepare(scenario), 0.0, controller=replace(c, law=law)).law
    if law == "adaptive":
        values["adaptation_gain"] = float(built.adaptation_gain)
    if law == "sliding-mode":
        if c.sliding_mode.switching_gain is not None:
            return None
        stall, inertia = _joint_scales(scenario)
        share = built.switching_gain / stall
        bandwidth = built.switching_gain / (built.boundary_layer * inertia)
        if not (np.allclose(share, share[0]) and np.allclose(bandwidth, bandwidth[0])):
            return None  # the default phi gives every joint another bandwidth
        values = {"lambda": float(built.lam[0]), "switching_share": float(share[0]),
                  "layer_bandwidth": float(bandwidth[0])}
    return {d.name: values[d.name] for d in tuning_space(scenario, law)}


def snippet_of(law: str, overrides: dict) -> str:
    """The tuned settings as TOML to paste into the scenario's [controller] tables."""
    top = [f"law = {toml_value(law)}"]
    tables: dict[str, list[str]] = {}
    for path, value in overrides.items():
        if path == "controller.law":
            continue
        parts = path.split(".")
        text = toml_value(value)  # every digit: the snippet carries the tuned DLCC exactly
        if len(parts) == 2:
            top.append(f"{parts[1]} = {text}")
        else:
            tables.setdefault(parts[1], []).append(f"{parts[2]} = {text}")
    lines = ["[controller]", *top]
    for table, rows in tables.items():
        lines += ["", f"[controller.{table}]", *rows]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, repr=False)
class TuneResult(ResultView):
    """A law tuned on a scenario: the best DLCC, its settings (the override values and a
    snippet to paste), the default's DLCC, the box searched and every point evaluated."""

    scenario: str
    law: str
    dlcc_kg: float | None
    limited_by: tuple[str, ...]
    parameters: dict[str, float]  # the best point's, by setting name
    settings: dict  # the scenario overrides (path: value) of the best point
    default_dlcc_kg: float | None
    default_limited_by: tuple[str, ...]
    space: tuple[Dimension, ...]
    budget: int
    points: list[TunePoint]
    status: TuneStatus = TuneStatus.COMPLETE
    provenance: Provenance = field(default_factory=Provenance, compare=False)

    @property
    def snippet(self) -> str:
        return snippet_of(self.law, self.settings)

    @property
    def interrupted(self) -> bool:
        return self.status == TuneStatus.INTERRUPTED

    def conclusion(self) -> str:
        """The tuning's finding in plain words, one paragraph."""
        if self.dlcc_kg is None:
            return f"No setting of {self.law} searched has a DLCC on this motion."
        settings = ", ".join(f"{k} = {v:g}" for k, v in self.parameters.items())
        text = (f"Tuned, {self.law} carries {self.dlcc_kg:.3f} kg on this motion ({settings}; "
                f"limited by the {' and '.join(self.limited_by) or 'no'} bound)")
        if self.default_dlcc_kg is not None:
            text += f", against {self.default_dlcc_kg:.3f} kg with its default settings"
        return text + "."

    def describe(self, folder: str | Path | None = None) -> str:
        """The tuning's findings as `dlcc tune` prints them."""
        lines = [f"{self.scenario}: {self.law} tuned for the largest DLCC "
                 f"({len(self.points)} of {self.budget} DLCC searches)"]
        if self.interrupted:
            kept = f" in {folder}/ (--resume continues)" if folder is not None else ""
            lines.append(f"  interrupted; the finished points are kept{kept}")
        for d in self.space:
            unit = f" {d.unit}" if d.unit else ""
            lines.append(f"  {d.name}: {d.low:g} to {d.high:g}{unit} ({d.why})")
        if self.default_dlcc_kg is not None:
            lines.append(f"  default settings: DLCC {self.default_dlcc_kg:.3f} kg, limited by "
                         f"{' and '.join(self.default_limited_by) or 'the ceiling'}")
        if self.dlcc_kg is not None:
            chosen = ", ".join(f"{k} = {v:g}" for k, v in self.parameters.items())
            lines.append(f"  best: DLCC {self.dlcc_kg:.3f} kg at {chosen}, limited by "
                         f"{' and '.join(self.limited_by) or 'the ceiling'}")
            lines.append("  to use it, paste into the scenario:")
            lines += [f"    {row}" if row else "" for row in self.snippet.splitlines()]
        if folder is not None:
            lines.append(f"  outputs in {folder}/")
        return "\n".join(lines)

    def headline(self) -> dict:
        return {"scenario": self.scenario, "law": self.law, "dlcc_kg": self.dlcc_kg,
                "default_dlcc_kg": self.default_dlcc_kg, "points": len(self.points),
                **self.parameters, "status": self.status}

    def rows(self) -> list[dict]:
        """One row per point evaluated: its parameters, DLCC and what binds."""
        return [{**p.parameters, "dlcc_kg": p.dlcc_kg, "limited_by": " and ".join(p.limited_by),
                 "status": p.status} for p in self.points]

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "law": self.law, "dlcc_kg": self.dlcc_kg,
                "limited_by": list(self.limited_by), "settings": self.settings,
                "parameters": self.parameters, "snippet": self.snippet,
                "default_dlcc_kg": self.default_dlcc_kg,
                "default_limited_by": list(self.default_limited_by),
                "space": [asdict(d) for d in self.space], "budget": self.budget,
                "status": self.status, "points": [p.as_dict() for p in self.points],
                **self.provenance.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> TuneResult:
        """The result back from its `as_dict` record (as read from tune.json)."""
        return cls(scenario=data["scenario"], law=data["law"],
                   dlcc_kg=json_float(data["dlcc_kg"]), limited_by=tuple(data["limited_by"]),
                   parameters={k: float(v) for k, v in data["parameters"].items()},
                   settings=dict(data["settings"]),
                   default_dlcc_kg=json_float(data["default_dlcc_kg"]),
                   default_limited_by=tuple(data["default_limited_by"]),
                   space=tuple(Dimension(**d) for d in data["space"]), budget=data["budget"],
                   points=[TunePoint.from_dict(p) for p in data["points"]],
                   status=TuneStatus(data["status"]), provenance=Provenance.from_dict(data))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """tune.json and tune-points.jsonl into folder (as a unit), then tune.png."""
        def write(stage: Path) -> list[Path]:
            points = stage / POINTS
            points.write_text("".join(json.dumps(line) + "\n" for line in _points_lines(
                self.scenario, self.law, self.space, self.provenance, self.points)),
                encoding="utf-8")
            return [write_json(stage / SCHEMA.record, self.as_dict()), points,
                    *write_scenario_copy(stage, self.provenance)]
        return write_result_folder(Path(folder), write, self.figures, plots)

    def figures(self) -> Figures:
        """tune.png: the DLCC against each setting, if any point was evaluated."""
        return [(SCHEMA.figures[0], lambda: tune_figure(self))] if self.points else []

    def plot(self, ax=None):
        """The DLCC against each setting (one panel per setting), into `ax` where given (a
        Figure or SubFigure: the panels are several)."""
        return plotted(tune_figure, self, ax=ax)

    @classmethod
    def load(cls, folder: str | Path) -> TuneResult:
        """The result a `save` (or `dlcc tune`) wrote into folder."""
        return cls.from_dict(read_result_json(Path(folder) / SCHEMA.record))


def tune_figure(result: TuneResult, figure=None):
    """The DLCC (kg) of every point evaluated against each setting (log axes where the
    setting is searched on a log scale), the best point and the default marked; into
    `figure` (a Figure or SubFigure) where given."""
    from dlcc.plots.common import canvas

    dims = result.space
    figure = canvas(figure, figsize=(4.2 * len(dims), 4.0), layout="constrained")
    axes = figure.subplots(1, len(dims), squeeze=False)
    dlcc = np.array([np.nan if p.dlcc_kg is None else p.dlcc_kg for p in result.points])
    order = np.arange(len(result.points))
    for ax, d in zip(axes[0], dims, strict=True):
        x = np.array([p.parameters[d.name] for p in result.points])
        shown = ax.scatter(x, dlcc, c=order, cmap="viridis", s=28, edgecolors="k",
                           linewidths=0.4, label="evaluated (colour: order)")
        if result.dlcc_kg is not None:
            ax.scatter([result.parameters[d.name]], [result.dlcc_kg], marker="*", s=300,
                       facecolors="none", edgecolors="tab:red", linewidths=2.0, zorder=5,
                       label=f"best {result.dlcc_kg:.3f} kg")
        if result.default_dlcc_kg is not None:
            ax.axhline(result.default_dlcc_kg, color="0.4", ls=":",
                       label=f"default {result.default_dlcc_kg:.3f} kg")
        if d.scale == "log":
            ax.set_xscale("log")
        ax.set_xlim(d.low, d.high)
        ax.set_xlabel(f"{d.name} ({d.unit})" if d.unit else d.name)
        ax.set_ylabel("DLCC (kg)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7.5, loc="best")
    figure.colorbar(shown, ax=axes[0, -1], label="evaluation")
    figure.suptitle(f"{result.scenario}: DLCC of {result.law} against its settings "
                    f"({len(result.points)} DLCC searches)", fontsize=10)
    return figure


def _scenario_key(provenance: Provenance) -> str:
    """What a resumed tuning must be run on: the scenario file's hash and overrides."""
    overrides = json.dumps(provenance.overrides, sort_keys=True, default=str)
    return hashlib.sha256(f"{provenance.scenario_sha256}\n{overrides}".encode()).hexdigest()


def _header(name: str, law: str, space, provenance: Provenance) -> dict:
    """The points file's first line: what the points are of."""
    return {"scenario": name, "law": law, "space": [asdict(d) for d in space],
            "key": _scenario_key(provenance)}


def _points_lines(name: str, law: str, space, provenance, points) -> list[dict]:
    return [_header(name, law, space, provenance), *(p.as_dict() for p in points)]


class _Log:
    """The live points file of a running tuning: a header, then one line per point."""

    def __init__(self, out: Path, scenario: Scenario, law: str, space, resume: bool):
        self.path = Path(out) / POINTS
        self.header = _header(scenario.name, law, space, Provenance.of(scenario, law))
        self.finished: dict[tuple, TunePoint] = {}
        if resume:
            if not self.path.is_file():
                raise InputError("command line", "--resume", str(out),
                                 f"holds no tuning to resume (no {POINTS})")
            lines = self.path.read_text(encoding="utf-8").splitlines()
            try:
                header = json.loads(lines[0])
                rows = []
                for line in lines[1:]:
                    try:
                        rows.append(TunePoint.from_dict(json.loads(line)))
                    except (ValueError, KeyError, TypeError):
                        break  # a partial last line (interrupted while writing)
            except (ValueError, IndexError) as exc:
                raise InputError(self.path, "header", str(exc), "is not a dlcc tune points "
                                 "file; start anew in another folder") from None
            if header != self.header:
                raise InputError(self.path, "header", header.get("law") if isinstance(
                    header, dict) else header, "was started on another scenario, law or box; "
                    "resume with the same ones, or start anew in another folder")
            for point in rows:
                self.finished[_key(point.parameters, space)] = point
        elif self.path.is_file():
            raise InputError("command line", "--out", str(out), "holds an unfinished tuning; "
                             "add --resume to continue it, or give another folder")
        Path(out).mkdir(parents=True, exist_ok=True)
        if not (Path(out) / MANIFEST).is_file():
            write_json(Path(out) / MANIFEST, {"complete": False, "command": "tune", "files": []})
        self.path.write_text("".join(json.dumps(line) + "\n" for line in [
            self.header, *(p.as_dict() for p in self.finished.values())]), encoding="utf-8")
        self.handle = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (held open)

    def append(self, point: TunePoint) -> None:
        self.handle.write(json.dumps(point.as_dict()) + "\n")
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


def _key(parameters: dict[str, float], space) -> tuple:
    return tuple(float(parameters[d.name]) for d in space)


class _Budget(Exception):
    """The optimiser has used its evaluations."""


def _capacity(scenario: Scenario, law: str, parameters: dict[str, float],
              executor: Executor) -> CapacityResult:
    tuned = load_scenario(scenario.file, {**scenario.overrides,
                                          **overrides_of(scenario, law, parameters)})
    return scenario_capacity(tuned, None, executor)


@reports_progress("search")
def tune(scenario: Scenario | str, law: str, budget: int = DEFAULT_BUDGET,
         out: str | Path | None = None, resume: bool = False, seed: int = 0,
         workers: int = 1, scheduler: str | None = None,
         executor: ExecutorChoice = "processes",
         progress: Callable[[int, int], None] | None = None,
         evaluated: Callable[[dict[str, float]], None] | None = None) -> TuneResult:
    """The law's settings that maximise the scenario's DLCC inside its tuning box, by
    differential evolution over `budget` DLCC searches (see the module's text). With `out`,
    each point is appended to out/tune-points.jsonl at once; `resume` continues from it.
    `evaluated(parameters)` is called before each new DLCC search (tests watch it)."""
    from scipy.optimize import differential_evolution

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    scenario.require_whole_motion("tuning")
    _check_law(law)
    _require_defaults(scenario, law)
    if not isinstance(budget, int) or budget < 1 or budget > 10_000:
        raise InputError("command line", "--budget", budget, "must be an integer 1 to 10000")
    if resume and out is None:
        raise InputError("tune", "resume", True, "needs an output folder to resume from")
    space = tuning_space(scenario, law)
    log = _Log(Path(out), scenario, law, space, resume) if out is not None else None
    done: dict[tuple, TunePoint] = dict(log.finished) if log else {}
    order: list[TunePoint] = []
    status = TuneStatus.COMPLETE
    default = default_parameters(scenario, law)
    if default is not None and not all(d.inside(default[d.name]) for d in space):
        default = None  # outside the box: never evaluated
    default_found: list[TunePoint] = []

    with make_executor(workers, scheduler, executor) as pool:
        def point_at(parameters: dict[str, float]) -> TunePoint:
            key = _key(parameters, space)
            if key not in done:
                if len(done) >= budget:
                    raise _Budget
                assert all(d.inside(parameters[d.name]) for d in space)
                if evaluated is not None:
                    evaluated(parameters)
                found = _capacity(scenario, law, parameters, pool)
                if found.status == SearchStatus.INTERRUPTED:
                    raise KeyboardInterrupt
                done[key] = TunePoint(parameters=parameters, dlcc_kg=found.dlcc_kg,
                                      limited_by=found.limited_by, status=found.status,
                                      self_saturated=found.self_saturated)
                if log is not None:
                    log.append(done[key])
            if done[key] not in order:
                order.append(done[key])
                if progress is not None:
                    progress(len(order), budget)
            return done[key]

        def objective(u: np.ndarray) -> float:
            point = point_at({d.name: d.value(x) for d, x in zip(space, u, strict=True)})
            return -(point.dlcc_kg or 0.0)

        x0 = None if default is None else [d.unit_of(default[d.name]) for d in space]
        try:
            if default is not None:
                default_found.append(point_at({d.name: d.value(x) for d, x in
                                               zip(space, x0, strict=True)}))
            else:  # not a point of the box: its DLCC only, for comparison
                law_only = {k: v for k, v in overrides_of(scenario, law, {}).items()
                            if k in ("controller.law", "controller.model_payload")}
                found = scenario_capacity(load_scenario(scenario.file, {
                    **scenario.overrides, **law_only}), None, pool)
                default_found.append(TunePoint({}, found.dlcc_kg, found.limited_by,
                                               found.status, found.self_saturated))
            if budget > 1:
                differential_evolution(
                    objective, [(0.0, 1.0)] * len(space), seed=seed, popsize=max(
                        2, min(8, budget // (3 * len(space)))), maxiter=10_000, tol=0.0,
                    polish=False, updating="immediate", workers=1, x0=x0)
        except _Budget:
            pass
        except KeyboardInterrupt:
            status = TuneStatus.INTERRUPTED
        finally:
            if log is not None:
                log.close()
    scored = [p for p in order if p.dlcc_kg is not None]
    best = max(scored, key=lambda p: p.dlcc_kg) if scored else None
    first = default_found[0] if default_found else None
    return TuneResult(
        scenario=scenario.name, law=law, dlcc_kg=best.dlcc_kg if best else None,
        limited_by=best.limited_by if best else (),
        parameters=dict(best.parameters) if best else {},
        settings=overrides_of(scenario, law, best.parameters) if best else {},
        default_dlcc_kg=first.dlcc_kg if first else None,
        default_limited_by=first.limited_by if first else (), space=space, budget=budget,
        points=order, status=status, provenance=Provenance.of(scenario, law))


def tuned_controllers(scenario: Scenario, laws: Sequence[str], budget: int,
                      progress: Callable[[int, int], None] | None = None,
                      workers: int = 1, scheduler: str | None = None,
                      executor: ExecutorChoice = "processes"):
    """The laws compared each at its best (`dlcc controllers --tuned`): each tuned on the
    scenario with `budget` DLCC searches; the ControllersResult of the searches at the best
    settings, and the TuneResults (their settings and the defaults' DLCC)."""
    from dlcc.analysis.controllers import ControllersResult
    from dlcc.outcomes import SweepStatus

    tuned, capacities, status = [], [], SweepStatus.COMPLETE
    try:
        with make_executor(workers, scheduler, executor) as pool:
            for law in laws:
                result = tune(scenario, law, budget=budget, workers=workers,
                              scheduler=scheduler, executor=executor)
                if result.interrupted or not result.parameters:
                    raise KeyboardInterrupt
                found = _capacity(scenario, law, result.parameters, pool)
                if found.status == SearchStatus.INTERRUPTED:
                    raise KeyboardInterrupt
                tuned.append(result)
                capacities.append(found)
                if progress is not None:
                    progress(len(tuned), len(laws))
    except KeyboardInterrupt:
        status = SweepStatus.INTERRUPTED
    compared = ControllersResult(scenario=scenario.name, laws=tuple(laws)[:len(capacities)],
                                 capacities=tuple(capacities), status=status,
                                 provenance=Provenance.of(scenario))
    return compared, tuned


def tuned_lines(tuned: Sequence[TuneResult]) -> list[str]:
    """Per law: the default's DLCC, the tuned DLCC and the settings that give it."""
    lines = ["  each law at its best (dlcc tune):"]
    for r in tuned:
        default = "?" if r.default_dlcc_kg is None else f"{r.default_dlcc_kg:.3f} kg"
        chosen = ", ".join(f"{k} = {v:g}" for k, v in r.parameters.items())
        lines.append(f"    {r.law}: default {default} -> tuned {r.dlcc_kg:.3f} kg at {chosen}")
    return lines
