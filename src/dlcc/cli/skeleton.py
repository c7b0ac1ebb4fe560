"""The one skeleton every result-producing command runs, and the output-folder policy.

`produce(args, job)`: the subject (the scenario with its --set overrides, validated as the
file; or what the command reads), the output folder checked before any long run, a progress
bar, the computation, the result published (stages "writing", then "published": results and
manifest, no figures), its text (`result.describe()`) printed, and the figures drawn into
the published folder (stage "drawing", unless --no-plots). A Ctrl-C at any moment is one
line (`interrupted_line`): once the results are published, it names their folder and says
the figures were not drawn.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dlcc.protocol import RESULT_KINDS
from dlcc.stages import reach

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_NO_KERNEL = 4
EXIT_NOT_SOLVED = 5
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: what a shell reports for `yes | head`'s yes


# The default output folder of each command: dlcc-out/<scenario name><suffix>, so no two
# commands share one (and a folder holding another command's results is never replaced);
# a study's is dlcc-out/<study name>, a comparison's RUN_DIR/compare.
FOLDER_SUFFIX = {kind.command: kind.suffix for kind in RESULT_KINDS
                 if kind.command not in ("study", "compare")}


def note_assumptions(scenario, varied=()) -> None:
    """What dlcc assumed about the scenario's robot (motors from URDF limits, ...), on stderr;
    `varied`: the dotted paths a study varies (not assumed)."""
    from dlcc.model.description import robot_assumptions

    for note in robot_assumptions(scenario.robot, scenario.robot_overrides, varied):
        print(f"note: robot {scenario.robot}: {note}", file=sys.stderr)


def load_command_scenario(args: argparse.Namespace):
    """The scenario of a command with its --set overrides applied (validated as the file)."""
    from dlcc.simulation.scenario import load_scenario, parse_override

    reach("loading")
    overrides = dict(parse_override(text) for text in args.set)
    if getattr(args, "until", None) is not None:
        overrides["until_s"] = args.until
    scenario = load_scenario(args.scenario, overrides)
    note_assumptions(scenario)
    return scenario


def scenario_and_folder(args: argparse.Namespace):
    """The validated scenario and its checked output folder (before any long run): --out,
    or dlcc-out/<scenario name><the command's suffix>; refused if it is or holds one of the
    files read, or holds another command's results."""
    from dlcc.io.output import result_folder_name
    from dlcc.simulation.scenario import scenario_files

    scenario = load_command_scenario(args)
    out = (Path(args.out) if args.out else Path("dlcc-out") / result_folder_name(
        scenario.name + FOLDER_SUFFIX[args.command]))
    check_out(out, scenario_files(scenario), args.command)
    return scenario, out


def check_out(out: Path, inputs, command: str) -> None:
    """Every command's output folder check: a folder dlcc may replace (not another command's
    results), none of its inputs; out becomes the folder this command publishes."""
    from dlcc.io.output import check_output_folder

    check_output_folder(out, inputs=inputs, command=command)
    _publishes(out)


def mark(folder: Path, args: argparse.Namespace) -> None:
    """Record in a written result folder which command wrote it (see check_out): the
    results are published."""
    from dlcc.io.output import record_command

    record_command(folder, args.command)
    reach("published")


def publish(args: argparse.Namespace, folder: Path, result) -> None:
    """Write a command's result into its folder, published as a whole (results and manifest,
    no figures: draw adds them after), and record which command wrote it."""
    reach("writing")
    result.save(folder, plots=False)  # the result writes its files, provenance included
    mark(folder, args)


def draw(args: argparse.Namespace, folder: Path, figures) -> None:
    """A command's figures, drawn into its result folder once the results are written there
    (unless --no-plots); a figure that fails is a warning, never a failed command."""
    if not args.no_plots:
        from dlcc.io import output

        reach("drawing")
        output.draw_figures(folder, figures)


# The folder the running command publishes and the identity of the manifest found in it
# when it was checked, so that a Ctrl-C can tell whether this run's results are in place.
PUBLISHING: list[tuple[Path, tuple[int, int, int] | None]] = []


def _file_id(path: Path) -> tuple[int, int, int] | None:
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_dev, info.st_ino, info.st_mtime_ns


def _publishes(out: Path) -> None:
    """Remember out as the folder this command publishes (and the manifest in it now)."""
    from dlcc.io.output import MANIFEST

    PUBLISHING[:] = [(out, _file_id(out / MANIFEST))]


def published_folder() -> Path | None:
    """The folder the running command has published, if it has: one whose manifest is
    complete and was written by this run (another file than the one there at the check;
    every manifest is written by an atomic rename). None before publishing."""
    if not PUBLISHING:
        return None
    from dlcc.io.output import MANIFEST

    out, before = PUBLISHING[0]
    manifest = out / MANIFEST
    now = _file_id(manifest)
    if now is None or now == before:
        return None
    try:
        record = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return out if isinstance(record, dict) and record.get("complete") is True else None


def interrupted_line() -> str:
    """What a Ctrl-C prints (the one place it is said): "dlcc: interrupted", and once the
    results are published, the folder that holds them and that the figures were not drawn."""
    folder = published_folder()
    if folder is None:
        return "dlcc: interrupted"
    return f"dlcc: interrupted: results written to {folder}, figures not drawn"


def _described(subject: Any, result, folder: Path) -> str:
    return result.describe(folder=folder)


@dataclass(frozen=True)
class Job:
    """What one result-producing command does inside the skeleton (see `produce`).

    compute(subject, folder, progress) -> result; label and unit: the progress bar's (no
    bar where unit is None); prepare(args) -> (subject, folder): the scenario and its
    checked folder by default; stage: the one reached before computing; publish(args,
    folder, result): write and publish (`publish` by default); text(subject, result,
    folder): what is printed (result.describe(folder=folder) by default); figures(result,
    folder): (folder, [(name, maker)]) pairs to draw; before_drawing(result): said on stderr
    before the figures; status(result): the exit status, after the figures."""

    compute: Callable[[Any, Path, Any], Any]
    figures: Callable[[Any, Path], Iterable[tuple[Path, Any]]]
    label: str = ""
    unit: str | None = "sim"
    prepare: Callable[[argparse.Namespace], tuple[Any, Path]] = scenario_and_folder
    stage: str = "simulating"
    publish: Callable[[argparse.Namespace, Path, Any], None] = publish
    text: Callable[[Any, Any, Path], str] = _described
    before_drawing: Callable[[Any], None] | None = None
    status: Callable[[Any], int] | None = None


def produce(args: argparse.Namespace, job: Job) -> int:
    """Run one result-producing command: subject and folder, progress, compute, publish,
    print the result's text, draw; the exit status (job.status, else 0)."""
    subject, folder = job.prepare(args)
    progress = None
    if job.unit is not None:
        from dlcc.protocol import ProgressBar

        progress = ProgressBar(job.label, unit=job.unit, terminal=True)
    reach(job.stage)
    try:
        result = job.compute(subject, folder, progress)
    finally:
        if progress is not None:
            progress.close()
    job.publish(args, folder, result)
    print(job.text(subject, result, folder))
    conclusion = getattr(result, "conclusion", None)
    if callable(conclusion):  # the finding in words, after the numbers
        print(textwrap.fill(conclusion(), width=100))
    if job.before_drawing is not None:
        job.before_drawing(result)
    for where, figures in job.figures(result, folder):
        draw(args, where, figures)
    return job.status(result) if job.status is not None else 0
