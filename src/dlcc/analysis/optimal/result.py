"""`OptimalResult` and `optimal_capacity`, the analysis that makes one: solves at N, 2N, 4N ...
intervals until converged, the inverse-dynamics and holding bounds, and the replay of the
finest motion; saved to and loaded from optimal.json and optimal.csv."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dlcc.analysis.optimal.bounds import (
    InverseDynamicsCapacity,
    holding_capacity,
    inverse_dynamics_capacity,
    prepared_motion_duration,
)
from dlcc.analysis.optimal.record import optimal_figures, read_optimal, write_optimal
from dlcc.analysis.optimal.replays import Replay, replay
from dlcc.analysis.optimal.transcription import (
    DEFAULT_INTERVALS,
    DEFAULT_REFINEMENTS,
    MESH_TOLERANCE,
    OptimalSolution,
    _problem,
    mesh_converged,
    solve,
)
from dlcc.control.trajectory import TABLE_TOLERANCE_RAD
from dlcc.errors import InputError
from dlcc.io.output import Figures
from dlcc.outcomes import OptimalStatus
from dlcc.protocol import ResultView, plotted, reports_progress
from dlcc.provenance import Provenance
from dlcc.records import fields_equal
from dlcc.simulation.runner import Prepared, check_reference_limits, prepare
from dlcc.simulation.scenario import (
    Scenario,
    load_scenario,
)

REFERENCE_SAMPLES = 201  # the scenario's own motion kept beside the optimum (figures)


def capacity_text(capacity: InverseDynamicsCapacity, timed: bool = True) -> str:
    """An inverse-dynamics or holding capacity as text: kg and where (and when) it binds."""
    if capacity.payload_kg is None:
        if capacity.feasible_from_kg is None:
            return "none (beyond the bounds at every payload)"
        return (f"none (beyond the bounds unloaded; inside them from "
                f"{capacity.feasible_from_kg:.4g} to {capacity.feasible_to_kg:.4g} kg)")
    if capacity.joint is None:
        return "unbounded"
    when = f" at {capacity.time_s:.4g} s" if timed else ""
    return f"{capacity.payload_kg:.4g} kg (joint {capacity.joint}{when})"




@dataclass(frozen=True, eq=False, repr=False)
class OptimalResult(ResultView):
    """The optimal-control DLCC of a scenario: solves at N, 2N, 4N ... intervals until
    converged (the finest is the answer), the inverse-dynamics capacity of the scenario's own
    motion, and the replay of the finest solved motion through the closed loop (None if none
    solved)."""

    scenario: str
    robot: str
    objective: str
    path: str
    inverse_dynamics: InverseDynamicsCapacity
    holding_start: InverseDynamicsCapacity  # at rest at the start pose: an upper bound
    holding_goal: InverseDynamicsCapacity  # at rest at the goal pose: an upper bound
    solutions: tuple[OptimalSolution, ...]
    replay: Replay | None
    reference_t: np.ndarray  # the scenario's own motion (s, rad), for comparison
    reference_q: np.ndarray
    replay_refused: str = ""  # why dlcc refused to simulate the optimal motion, if it did
    converged: bool = False  # the last doubling of N moved the optimum < mesh_tolerance
    mesh_tolerance: float = MESH_TOLERANCE
    motion_refused: str = ""  # why dlcc refuses to simulate the scenario's own motion, if it does
    provenance: Provenance = dataclasses.field(default_factory=Provenance, compare=False)

    __eq__ = fields_equal

    @property
    def best(self) -> OptimalSolution:
        """The finest solve (the answer; its status says whether it has a number)."""
        return self.solutions[-1]

    @property
    def payload_kg(self) -> float | None:
        return self.best.payload_kg

    @property
    def gain_over_motion(self) -> float | None:
        """The optimum over the inverse-dynamics capacity of the scenario's own motion (>= 1
        for an honest optimum; None where either is missing or the motion carries nothing)."""
        own = self.inverse_dynamics.payload_kg
        if self.payload_kg is None or not own or not math.isfinite(own):
            return None
        return self.payload_kg / own

    def plot(self, kind: str = "convergence", ax=None):
        """A figure of the result: "convergence" (payload against intervals), "joints" (the
        optimal motion beside the scenario's) or "torques" (against their bounds); the last
        two need a solved motion."""
        from dlcc import plots

        figures = {"convergence": plots.optimal_convergence, "joints": plots.optimal_joints,
                   "torques": plots.optimal_torques}
        if kind not in figures:
            raise InputError("plot", "kind", kind, f"must be one of {', '.join(figures)}")
        if kind != "convergence" and not self.best.solved:
            raise InputError("plot", "kind", kind, "needs a solved motion; this result's "
                             f"finest solve ended {self.best.status}")
        return plotted(figures[kind], self, ax=ax)

    def conclusion(self) -> str:
        """The optimal solve's finding in plain words, one paragraph."""
        best = self.best
        if not best.solved:
            return (f"The optimal-control problem was not solved ({best.status}): no bound "
                    "from it.")
        bound = self.inverse_dynamics.payload_kg
        text = (f"With the motion itself optimised ({self.objective}), the motors carry "
                f"{best.payload_kg:.3f} kg in {best.duration_s:.3f} s, the optimal bound "
                "(IPOPT's local optimum) for exact tracking, the payload held at rest at the "
                "exact end poses; a law may exceed it by using the error allowance")
        if bound is not None:
            text += (f"; on the scenario's own motion, inverse dynamics (a perfect tracker) "
                     f"allows {bound:.3f} kg")
        return text + "."

    def describe(self, folder: str | Path | None = None) -> str:
        """The result as `dlcc optimal-capacity` prints it: the method, the capacities of the
        scenario's motion and at rest, each solve, the mesh, the gain, the replay, the folder
        (where given)."""
        payload = self.objective == "payload"
        best = self.best
        method = (f"multiple shooting, {best.rk4_steps} RK4 steps per interval"
                  if best.rk4_steps else
                  f"{best.transcription} collocation in inverse-dynamics form")
        lines = [f"{self.scenario}: optimal-control {'DLCC' if payload else 'minimum time'} "
                 f"({self.path} path, rest to rest; {method}; IPOPT)",
                 f"  inverse-dynamics capacity of the scenario's motion: "
                 f"{capacity_text(self.inverse_dynamics)}",
                 f"  holding capacity at rest: start {capacity_text(self.holding_start, False)}, "
                 f"goal {capacity_text(self.holding_goal, False)}"]
        for solution in self.solutions:
            if not solution.solved:
                answer = "no number"
            else:
                answer = (f"{solution.payload_kg:.6g} kg" if payload
                          else f"{solution.duration_s:.6g} s")
            lines.append(f"  N = {solution.intervals:4d}: {answer:>13}  {solution.status} "
                         f"(IPOPT: {solution.solver_status}), {solution.iterations} iterations, "
                         f"{solution.wall_time_s:.2f} s"
                         + (f", torque {solution.bound_excess_nm:.3g} N m beyond its bound "
                            "between the nodes" if solution.bound_excess_nm else ""))
        lines.append(f"  mesh {'converged' if self.converged else 'NOT converged'} (the last "
                     f"doubling of N moved the optimum {'<' if self.converged else '>='} "
                     f"{100 * self.mesh_tolerance:g} %)")
        if self.motion_refused:
            lines.append(f"  (the scenario's own motion is not simulated: {self.motion_refused})")
        gain = self.gain_over_motion
        if payload and gain is not None:
            lines.append(f"  optimum / the scenario's motion's capacity: {gain:.3f}")
        if self.replay_refused:
            lines.append(f"  replay refused: {self.replay_refused}")
        if self.replay is not None:
            replay = self.replay
            where = (f" (joint {replay.violation_joint} at {replay.violation_time_s:.4g} s)"
                     if replay.violation_joint else "")
            lines.append(f"  replay (FL knowing the load, step {1e3 * replay.step_s:.4g} ms): "
                         f"{replay.status}; torque beyond its bound "
                         f"{replay.max_violation_nm:.3g} N m{where}, max torque ratio "
                         f"{replay.max_torque_ratio:.4f}, max error "
                         f"{1e3 * replay.max_error_m:.3g} mm")
        if folder is not None:
            lines.append(f"  outputs in {folder}/ (optimal.csv: the motion as a joint table)")
        return "\n".join(lines)


    def headline(self) -> dict:
        return {"scenario": self.scenario, "objective": self.objective, "path": self.path,
                "status": self.best.status, "payload_kg": self.payload_kg,
                "duration_s": self.best.duration_s,
                "inverse_dynamics_kg": self.inverse_dynamics.payload_kg,
                "gain_over_motion": self.gain_over_motion}

    def rows(self) -> list[dict]:
        """One row per solve (convergence in the number of intervals)."""
        return self.convergence()

    def convergence(self) -> list[dict]:
        """Per solve: intervals, status, payload (kg), duration (s), iterations, wall time,
        and the continuous torque check."""
        return [{"intervals": s.intervals, "status": s.status, "solver_status": s.solver_status,
                 "payload_kg": s.payload_kg, "duration_s": s.duration_s,
                 "iterations": s.iterations, "wall_time_s": s.wall_time_s,
                 "defect_rad": s.defect_rad, "bound_excess_nm": s.bound_excess_nm,
                 "fits_from_kg": s.fits_from_kg, "fits_to_kg": s.fits_to_kg}
                for s in self.solutions]

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "robot": self.robot, "objective": self.objective,
                "path": self.path, "payload_kg": self.payload_kg,
                "duration_s": self.best.duration_s, "status": self.best.status,
                "inverse_dynamics": self.inverse_dynamics.as_dict(),
                "holding_start": self.holding_start.as_dict(),
                "holding_goal": self.holding_goal.as_dict(),
                "convergence": self.convergence(),
                "replay": None if self.replay is None else self.replay.as_dict(),
                "replay_refused": self.replay_refused, "converged": self.converged,
                "mesh_tolerance": self.mesh_tolerance, "motion_refused": self.motion_refused,
                "reference_t": self.reference_t.tolist(),
                "reference_q": self.reference_q.tolist(),
                "solutions": [s.as_dict(samples=False) for s in self.solutions],
                **self.provenance.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> OptimalResult:
        """The result from its optimal.json record (the finest solve without its dense
        samples, which optimal.csv holds: see `load`)."""
        return cls(scenario=data["scenario"], robot=data["robot"],
                   objective=data["objective"], path=data["path"],
                   inverse_dynamics=InverseDynamicsCapacity.from_dict(data["inverse_dynamics"]),
                   holding_start=InverseDynamicsCapacity.from_dict(data["holding_start"]),
                   holding_goal=InverseDynamicsCapacity.from_dict(data["holding_goal"]),
                   solutions=tuple(OptimalSolution.from_dict(s) for s in data["solutions"]),
                   replay=None if data["replay"] is None else Replay.from_dict(data["replay"]),
                   replay_refused=data["replay_refused"],
                   # a record of dlcc before mesh refinement: N fixed, no convergence asked
                   converged=data.get("converged", False),
                   mesh_tolerance=data.get("mesh_tolerance", 0.0),
                   motion_refused=data.get("motion_refused", ""),
                   reference_t=np.array(data["reference_t"], dtype=float),
                   reference_q=np.array(data["reference_q"], dtype=float).reshape(
                       len(data["reference_t"]), -1), provenance=Provenance.from_dict(data))

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """optimal.json and optimal.csv (the finest motion) into folder as a unit, then the
        figures (unless plots is False)."""
        return write_optimal(self, Path(folder), plots)

    @classmethod
    def load(cls, folder: str | Path) -> OptimalResult:
        """The result a `save` (or `dlcc optimal-capacity`) wrote into folder."""
        return read_optimal(cls, folder)

    def figures(self) -> Figures:
        """The figures `save` draws: (file name, a callable drawing it)."""
        return optimal_figures(self)


@reports_progress("solve")
def optimal_capacity(scenario: Scenario | str, intervals: int = DEFAULT_INTERVALS, *,
                     refinements: int = DEFAULT_REFINEMENTS,
                     mesh_tolerance: float = MESH_TOLERANCE, objective: str = "payload",
                     path: str = "free", payload_kg: float | None = None, check_replay: bool = True,
                     progress: Callable[[int, int], None] | None = None,
                     **options) -> OptimalResult:
    """The optimal-control DLCC (or minimum time) of a scenario, refined: solved at
    `intervals`, then at twice as many, each solve warm started from the one before
    (interpolated), until the optimum moves less than mesh_tolerance (relative) between two
    solves or after `refinements` doublings (mesh_tolerance 0: all of them), with the
    inverse-dynamics capacity of its own motion and the replay of the finest solved motion.
    `options` go to `solve`."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if isinstance(refinements, bool) or not isinstance(refinements, int) or not (
            0 <= refinements <= 8):
        raise InputError(scenario.file, "refinements", refinements, "must be 0 to 8")
    if not (isinstance(mesh_tolerance, int | float) and math.isfinite(mesh_tolerance)
            and 0 <= mesh_tolerance < 1):
        raise InputError(scenario.file, "mesh_tolerance", mesh_tolerance,
                         "must be a number in [0, 1) (the optimum's relative change)")
    prepared = prepare(scenario, check_limits=False)  # the optimum keeps its own limits
    motion_refused = _motion_refusal(prepared)
    inverse = inverse_dynamics_capacity(prepared)
    problem = _problem(prepared)
    counts = [intervals * 2**i for i in range(refinements + 1)]
    solutions: list[OptimalSolution] = []
    converged = False
    for done, n in enumerate(counts):
        warm = solutions[-1] if solutions and solutions[-1].solved else None
        if warm is not None and objective == "time":
            options = {**options, "duration_s": warm.duration_s}
        found = solve(prepared, n, objective=objective, path=path, payload_kg=payload_kg,
                      warm=warm, **options)
        if found.status == OptimalStatus.INTERRUPTED:  # Ctrl-C inside IPOPT
            raise KeyboardInterrupt
        if solutions:
            solutions[-1] = solutions[-1].without_samples()
        solutions.append(found)
        if progress is not None:
            progress(done + 1, len(counts))
        converged = mesh_converged(solutions, mesh_tolerance)
        if converged:
            break
    best = solutions[-1]
    checked, refused = None, ""
    if check_replay and best.solved:
        try:
            checked = replay(prepared, best)
        except InputError as exc:  # e.g. the motion between nodes beyond a speed limit
            refused = exc.rule
        except ValueError as exc:  # the joint table refused (too sparse for its interpolant)
            refused = str(exc)
            if best.defect_rad and best.defect_rad > TABLE_TOLERANCE_RAD:
                refused += (f" (here the shooting nodes' defect, {best.defect_rad:.3g} rad, "
                            "breaks the table: more intervals shrink it)")
    shown = np.linspace(0.0, prepared_motion_duration(prepared), REFERENCE_SAMPLES)
    return OptimalResult(scenario=scenario.name, robot=scenario.robot, objective=objective,
                         path=path, inverse_dynamics=inverse,
                         holding_start=holding_capacity(prepared, problem.q_start),
                         holding_goal=holding_capacity(prepared, problem.q_goal),
                         solutions=tuple(solutions), replay=checked, reference_t=shown,
                         reference_q=prepared.trajectory.sample(shown)[0],
                         replay_refused=refused, converged=converged,
                         mesh_tolerance=float(mesh_tolerance), motion_refused=motion_refused,
                         provenance=Provenance.of(scenario))


def _motion_refusal(prepared: Prepared) -> str:
    """Why dlcc would refuse to simulate the scenario's own motion (it leaves a joint limit),
    or an empty string: the optimum does not follow it, so it is only noted."""
    try:
        check_reference_limits(prepared.robot, prepared.reference, prepared.scenario)
    except InputError as exc:
        return f"{exc.value}: {exc.rule}"
    return ""


def load_optimal(folder: str | Path) -> OptimalResult:
    """optimal.json and optimal.csv (the finest solve's dense samples) back into an
    OptimalResult (as OptimalResult.load)."""
    return read_optimal(OptimalResult, folder)
