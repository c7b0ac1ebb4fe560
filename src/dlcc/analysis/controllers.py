"""The DLCC by controller: one motion, every control law, the capacity each one reaches.

For each law (dlcc.control.laws) the scenario's DLCC search runs with that law in place of the
scenario's, all else equal (motion, arm, motors, bounds, the law's own settings from the
scenario's [controller.LAW] tables). The adaptive law estimates the payload, so it always runs
with a payload-free model; the others keep the scenario's `model_payload`. The result tells a
designer how much of the arm's torque capacity each law turns into carried load, and what
binds (the error bound or a motor).
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import ClassVar

from dlcc.analysis.capacity_search import CapacityResult, limited_by_text, scenario_capacity
from dlcc.analysis.executors import ExecutorChoice, SerialExecutor, make_executor
from dlcc.errors import InputError
from dlcc.io.output import (
    Figures,
    plotted_figure,
    write_json,
    write_result_folder,
    write_scenario_copy,
    write_text,
)
from dlcc.io.record import RecordSchema
from dlcc.io.rundir import read_result_json
from dlcc.outcomes import SearchStatus, SweepStatus
from dlcc.protocol import ResultView, plotted, reports_progress
from dlcc.provenance import KEYS as PROVENANCE_KEYS
from dlcc.provenance import Provenance
from dlcc.simulation.scenario import CONTROL_LAWS, ControllerSpec, Scenario, load_scenario

# controllers.json (the whole result), controllers.csv (a row per law: `rows()`, numbers
# written with repr, empty cells for None), then controllers.png where a law finished.
SCHEMA = RecordSchema(
    record="controllers.json",
    keys=("scenario", "laws", "status", "best", "rows", "capacities", *PROVENANCE_KEYS),
    optional_keys=("optimal_bound_kg",),  # with_optimal_bound's
    tables=("controllers.csv",), figures=("controllers.png",))


def law_controller(scenario: Scenario, law: str) -> ControllerSpec:
    """The scenario's controller spec with `law` in place of its own."""
    model = "none" if law == "adaptive" else scenario.controller.model_payload
    return replace(scenario.controller, law=law, model_payload=model)


# What the optimal-control DLCC bounds (dlcc.analysis.optimal): the motions that start and end
# held at rest at the exact end poses, every torque inside the speed-dependent bound. A closed
# loop need not: measured on paper-ptp, whose bound is the 6.668 kg holding capacity at the
# start pose, pid-fl tuned carries 6.952 kg (104 %) while joint 2 sags against its torque and
# commands up to 2.9 % above its stall torque (tests/test_controllers.py).
OPTIMAL_BOUND = "optimal bound for exact tracking"
OPTIMAL_BOUND_CAVEAT = "a law may exceed it by using the error allowance"
OPTIMAL_BOUND_HOW = ("the arm sags within the error bound instead of holding the payload at an "
                     "end pose, and a joint moving against its torque has more than its stall "
                     "torque, Eqs. 22-23")


@dataclass(frozen=True, repr=False)
class ControllersResult(ResultView):
    """The DLCC search of one scenario under each law, in the order searched."""

    # what the optimal bound is, and what it is not, in words (the table's and the figure's)
    bound_name: ClassVar[str] = OPTIMAL_BOUND
    bound_caveat: ClassVar[str] = OPTIMAL_BOUND_CAVEAT

    scenario: str
    laws: tuple[str, ...]
    capacities: tuple[CapacityResult, ...]  # one per law
    status: SweepStatus  # interrupted if Ctrl-C stopped the comparison early
    # kg: the optimal-control DLCC of the scenario's motion time (dlcc optimal-capacity), where
    # asked for (with_optimal_bound); else None. A bound for exact tracking only (OPTIMAL_BOUND)
    optimal_bound_kg: float | None = None
    # where it came from (not compared: not what it is); law: the scenario's own
    provenance: Provenance = field(default_factory=Provenance, compare=False)

    def capacity_of(self, law: str) -> CapacityResult:
        """The search under the law called `law`."""
        return self.capacities[self.laws.index(law)]

    @property
    def best(self) -> str | None:
        """The law with the largest DLCC (the first of equals), or None if none was found."""
        found = [(c.dlcc_kg, -i, law) for i, (law, c) in enumerate(zip(
            self.laws, self.capacities, strict=True)) if c.dlcc_kg is not None]
        return max(found)[2] if found else None

    def rows(self) -> list[dict]:
        """One flat record per law: DLCC, what binds, each constraint's capacity and status."""
        rows = []
        for law, found in zip(self.laws, self.capacities, strict=True):
            binding = found.binding
            rows.append({
                "law": law, "dlcc_kg": found.dlcc_kg,
                "limited_by": limited_by_text(found.limited_by),
                "status": found.status,
                **{f"capacity_{p.constraint}_kg": p.capacity_kg for p in found.constraints},
                **{f"capacity_{p.constraint}_status": p.status for p in found.constraints},
                "binding_joint": binding.joint if binding else None,
                "binding_time_s": binding.time_s if binding else None,
                "simulations": len(found.evaluations)})
        return rows

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "laws": list(self.laws), "status": self.status,
                "best": self.best, "rows": self.rows(),
                "capacities": [c.as_dict() for c in self.capacities],
                **({} if self.optimal_bound_kg is None
                   else {"optimal_bound_kg": self.optimal_bound_kg}),
                **self.provenance.as_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> ControllersResult:
        """The result back from its `as_dict` record (controllers.json)."""
        return cls(scenario=data["scenario"], laws=tuple(data["laws"]),
                   capacities=tuple(CapacityResult.from_dict(c) for c in data["capacities"]),
                   status=SweepStatus(data["status"]),
                   optimal_bound_kg=data.get("optimal_bound_kg"),
                   provenance=Provenance.from_dict(data))

    def with_optimal_bound(self, scenario: Scenario | str) -> ControllersResult:
        """The comparison with the optimal-control DLCC of `scenario` (dlcc optimal-capacity at
        its defaults: Hermite-Simpson refined to 0.1 %, no replay) as its bound for exact
        tracking (OPTIMAL_BOUND)."""
        from dlcc.analysis.optimal import optimal_capacity

        bound = optimal_capacity(scenario, check_replay=False).payload_kg
        return replace(self, optimal_bound_kg=None if bound is None else float(bound))

    def __eq__(self, other) -> bool:
        if not isinstance(other, ControllersResult):
            return NotImplemented
        # the records, provenance left out (where a result came from, not what it is)
        return _content(self.as_dict()) == _content(other.as_dict())

    __hash__ = None

    def save(self, folder: str | Path, plots: bool = True) -> list[Path]:
        """controllers.json and controllers.csv into folder (as a unit), then controllers.png
        (unless plots is False)."""
        rows = self.rows()
        header = list(rows[0]) if rows else ["law"]
        lines = [",".join(header)] + [",".join(
            "" if row[k] is None else repr(row[k]) if isinstance(row[k], float) else str(row[k])
            for k in header) for row in rows]

        def write(stage: Path) -> list[Path]:
            return [write_json(stage / SCHEMA.record, self.as_dict()),
                    write_text(stage / SCHEMA.tables[0], "\n".join(lines) + "\n"),
                    *write_scenario_copy(stage, self.provenance)]
        return write_result_folder(Path(folder), write, self.figures, plots)

    def figures(self) -> Figures:
        """controllers.png (bars per law), if any law finished."""
        return ([(SCHEMA.figures[0], plotted_figure("controllers_figure", self))]
                if self.laws else [])

    @classmethod
    def load(cls, folder: str | Path) -> ControllersResult:
        """The result a `save` (or `dlcc controllers`) wrote into folder."""
        return cls.from_dict(read_result_json(Path(folder) / SCHEMA.record))

    def plot(self, ax=None):
        """Bar figure: each law's capacity under each constraint, the DLCC marked."""
        from dlcc import plots

        return plotted(plots.controllers_figure, self, ax=ax)

    def headline(self) -> dict:
        return {"scenario": self.scenario, "best": self.best,
                **{f"dlcc_{law}_kg": c.dlcc_kg for law, c in zip(self.laws, self.capacities,
                                                                  strict=True)},
                "status": self.status}

    def conclusion(self) -> str:
        """The comparison of laws in plain words, one paragraph."""
        found = [(law, c) for law, c in zip(self.laws, self.capacities, strict=True)
                 if c.dlcc_kg is not None]
        if not found:
            return "No control law has a DLCC on this motion."
        law, best = max(found, key=lambda item: item[1].dlcc_kg)
        worst_law, worst = min(found, key=lambda item: item[1].dlcc_kg)
        text = (f"Under {law} the arm carries the most, {best.dlcc_kg:.3f} kg (limited by the "
                f"{' and '.join(best.limited_by) or 'no'} bound)")
        if worst_law != law:
            text += f"; under {worst_law} the least, {worst.dlcc_kg:.3f} kg"
        return text + ": the law, with the same motors, sets how much the arm carries."

    def describe(self, folder: str | Path | None = None, asked: int | None = None,
                 scenario: Scenario | None = None) -> str:
        """The comparison as `dlcc controllers` prints it: the search's bounds (of
        `scenario`, else of the searches), the table, the largest DLCC (or how many of the
        `asked` laws were searched before an interrupt), the folder."""
        if scenario is not None:
            bound, resolution = scenario.error_bound_m, scenario.capacity.resolution_kg
            ceiling = scenario.capacity.ceiling_kg
        elif self.capacities:
            first = self.capacities[0]
            bound, resolution, ceiling = first.error_bound_m, first.resolution_kg, first.ceiling_kg
        else:
            bound = None
        lines = [f"{self.scenario}: DLCC by control law" + (
            "" if bound is None else f" (error bound {1e3 * bound:g} mm, resolution "
            f"{1e3 * resolution:g} g, ceiling {ceiling:g} kg)")]
        if self.laws:
            lines.append(self.table())
        where = "" if folder is None else f"; kept in {folder}/"
        if self.status == SearchStatus.INTERRUPTED:
            of = f" of {asked}" if asked is not None else ""
            lines.append(f"  interrupted after {len(self.laws)}{of} laws{where}")
        else:
            where = "" if folder is None else f"; outputs in {folder}/"
            if self.optimal_bound_kg is not None:
                best = self.capacity_of(self.best).dlcc_kg if self.best else None
                share = ("" if not best or not self.optimal_bound_kg else
                         f"; the best law carries {100 * best / self.optimal_bound_kg:.0f} % of it")
                lines += textwrap.wrap(f"{OPTIMAL_BOUND} (dlcc optimal-capacity, held at rest "
                                       f"at the exact end poses): {self.optimal_bound_kg:.3f} "
                                       f"kg{share}", width=96, initial_indent="  ",
                                       subsequent_indent="    ")
                lines += textwrap.wrap(f"({OPTIMAL_BOUND_CAVEAT}: {OPTIMAL_BOUND_HOW})",
                                       width=96, initial_indent="    ",
                                       subsequent_indent="     ")
            lines.append(f"  largest DLCC: {self.best}{where}")
        return "\n".join(lines)

    def table(self) -> str:
        """The comparison as aligned text, one line per law."""
        width = max(len(law) for law in self.laws)
        lines = []
        for law, found in zip(self.laws, self.capacities, strict=True):
            parts = ", ".join(f"{p.constraint} {_kg(p.capacity_kg, p.status)}"
                              for p in found.constraints)
            limited = (f"limited by {limited_by_text(found.limited_by)}" if found.limited_by
                       else "no bound broken below the ceiling")
            lines.append(f"  {law:<{width}}  DLCC {_kg(found.dlcc_kg, found.status):>10}  "
                         f"{limited:<24} ({parts})")
        return "\n".join(lines)


def _content(record):
    """A record without its provenance keys, at every level."""
    if isinstance(record, dict):
        return {k: _content(v) for k, v in record.items() if k not in PROVENANCE_KEYS}
    if isinstance(record, list):
        return [_content(v) for v in record]
    return record


def _kg(value: float | None, status: SearchStatus) -> str:
    if value is None:
        return "?"
    return f"{'>= ' if status == SearchStatus.ABOVE_CEILING else ''}{value:.3f} kg"


def _law_capacity(scenario: Scenario, law: str) -> CapacityResult:
    found = scenario_capacity(scenario, law_controller(scenario, law), SerialExecutor())
    if found.status == SearchStatus.INTERRUPTED:
        raise KeyboardInterrupt  # the search kept Ctrl-C to itself: the comparison stops too
    return found


@reports_progress("law")
def controllers(scenario: Scenario | str, laws: Sequence[str] = CONTROL_LAWS, workers: int = 1,
                scheduler: str | None = None, progress: Callable | None = None,
                executor: ExecutorChoice = "processes") -> ControllersResult:
    """The DLCC of a scenario under each law (default: all); laws run in parallel."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    laws = tuple(laws)
    for law in laws:
        if law not in CONTROL_LAWS:
            raise InputError("controllers", "law", law,
                             f"must be one of {', '.join(CONTROL_LAWS)}")
    if not laws or len(set(laws)) != len(laws):
        raise InputError("controllers", "laws", list(laws), "needs one or more distinct laws")
    capacities, status = [], SweepStatus.COMPLETE
    with make_executor(workers, scheduler, executor) as pool:
        try:
            for found in pool.imap(partial(_law_capacity, scenario), laws):
                capacities.append(found)
                if progress is not None:
                    progress(len(capacities), len(laws))
        except KeyboardInterrupt:
            status = SweepStatus.INTERRUPTED
    return ControllersResult(scenario=scenario.name, laws=laws[:len(capacities)],
                             capacities=tuple(capacities), status=status,
                             provenance=Provenance.of(scenario))
