"""Benchmark: dlcc commands as whole processes, with and without figures, in one run.

Run on demand: `.venv/bin/python benchmarks/bench_commands.py [--repeats N]
[--against "PREFIX"]`. Times `dlcc capacity paper-ptp` and `dlcc simulate paper-ptp`, each
with figures and with `--no-plots`, and `import dlcc.cli` alone (the interpreter's and the
imports' share), as processes started the way a user starts them, alternating so that the
machine's drift hits all alike; reported are wall time and the process's CPU time (user +
system, less disturbed by other work on the cores), best and median. `--against` runs the
same commands with another command prefix too (another checkout, e.g. "python
/path/to/dlcc-main.py"), for before/after ratios in one run. Issue 19's targets:
`dlcc capacity paper-ptp` <= 1.5 s, with `--no-plots` <= 1.0 s; issue 28's: with
`--no-plots` <= 0.25 s on an idle machine (the CLI imports only the command's modules: `dlcc
robots` and "import numpy, pinocchio" are printed beside it, the floor a search stands on).
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCRIPT = Path(sys.executable).parent / "dlcc"  # the console script, as a user runs it
DLCC = [str(SCRIPT)] if SCRIPT.is_file() else [sys.executable, "-m", "dlcc.cli"]
COMMANDS = {
    "robots": ["robots"],  # the CLI's own start-up: parser and a listing, no computation
    "capacity paper-ptp": ["capacity", "paper-ptp"],
    "capacity paper-ptp --no-plots": ["capacity", "paper-ptp", "--no-plots"],
    "simulate paper-ptp": ["simulate", "paper-ptp"],
    "simulate paper-ptp --no-plots": ["simulate", "paper-ptp", "--no-plots"],
}


def environment(folder: Path) -> dict[str, str]:
    """The processes' environment: Python's bytecode cached as in a user's installation (an
    environment that says PYTHONDONTWRITEBYTECODE, as some sandboxes do, would have every run
    compile dlcc's sources again: 60 ms of a 0.3 s command), the cache kept in `folder`
    rather than beside the sources (another checkout timed with --against is not written
    into)."""
    env = {key: value for key, value in os.environ.items()
           if key != "PYTHONDONTWRITEBYTECODE"}
    return env | {"PYTHONWARNINGS": "ignore", "PYTHONPYCACHEPREFIX": str(folder)}


def timed(argv: list[str], out: Path, env: dict[str, str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one process writing into out (removed first)."""
    shutil.rmtree(out, ignore_errors=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=env)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


# what dlcc.cli.main asks of the BLAS pool before numpy loads (its _one_blas_thread)
ONE_THREAD = "import os; os.environ.setdefault('OPENBLAS_NUM_THREADS', '1'); "

# One `dlcc capacity paper-ptp --no-plots` in a child process, its CPU time phase by phase:
# numpy and Pinocchio, the CLI, the modules the command imports, then the command itself
# (which imports the rest it needs: the generated-library cache). The BLAS thread pool is
# asked for one thread first, as dlcc.cli.main does before numpy loads (its _one_blas_thread).
BREAKDOWN = """
import sys, time
cpu = time.process_time
marks = [("interpreter start-up", cpu())]
import os; os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
import numpy, pinocchio
marks.append(("import numpy, pinocchio", cpu()))
from dlcc.cli import main
marks.append(("import dlcc.cli", cpu()))
import dlcc.analysis.capacity_search, dlcc.cli.commands.results
marks.append(("import the capacity modules", cpu()))
main(["capacity", "paper-ptp", "--no-plots", "--out", sys.argv[1]])
marks.append(("the command (6 simulations, its other imports, the folder)", cpu()))
last = 0.0
for label, at in marks:
    print(f"{label}\t{at - last:.4f}", file=sys.stderr)
    last = at
"""


def breakdown(env: dict[str, str], out: Path, repeats: int) -> list[str]:
    """Where `dlcc capacity paper-ptp --no-plots` spends its CPU time (medians), as lines."""
    phases: dict[str, list[float]] = {}
    for _ in range(repeats):
        shutil.rmtree(out, ignore_errors=True)
        done = subprocess.run([sys.executable, "-c", BREAKDOWN, str(out)], check=True,
                              capture_output=True, text=True, env=env)
        for line in done.stderr.splitlines():
            label, _, value = line.rpartition("\t")
            if label:
                phases.setdefault(label, []).append(float(value))
    return [f"  capacity paper-ptp --no-plots, CPU by phase (median of {repeats}):",
            *(f"    {label:60s} {statistics.median(values):6.3f} s"
              for label, values in phases.items())]


def _bare(name: str) -> bool:
    """Whether a timed run writes no folder (an import, a listing): no --out."""
    return name.startswith("import ") or name.endswith("robots")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--against", help="another dlcc command prefix to time alike")
    args = parser.parse_args()
    prefixes = {"": DLCC}
    if args.against:
        prefixes["against: "] = shlex.split(args.against)
    runs: dict[str, list[str]] = {
        "import dlcc.cli": [sys.executable, "-c", "import dlcc.cli"],
        "import numpy, pinocchio": [sys.executable, "-c",
                                    ONE_THREAD + "import numpy, pinocchio"]}
    for label, prefix in prefixes.items():
        for name, command in COMMANDS.items():
            runs[label + name] = [*prefix, *command]
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out"
        env = environment(Path(folder) / "pycache")
        for name, argv in list(runs.items()):  # warm-up: the file cache, Python's bytecode
            try:
                timed(argv + ([] if _bare(name) else ["--out", str(out)]), out, env)
            except subprocess.CalledProcessError:  # e.g. --no-plots on an older dlcc
                print(f"  (skipped: {name} fails)")
                del runs[name], times[name]
        for _ in range(args.repeats):
            for name, argv in runs.items():
                extra = [] if _bare(name) else ["--out", str(out)]
                times[name].append(timed(argv + extra, out, env))
        phases = breakdown(env, out, args.repeats)
    print(f"dlcc commands as processes, {args.repeats} repeats (seconds: best / median)")
    for name, values in times.items():
        wall, cpu = [v[0] for v in values], [v[1] for v in values]
        print(f"  {name:42s} wall {min(wall):6.3f} / {statistics.median(wall):6.3f}   "
              f"cpu {min(cpu):6.3f} / {statistics.median(cpu):6.3f}")
    print("\n".join(phases))
    if args.against:
        print("  this / against (median wall, median CPU):")
        for name in (n for n in COMMANDS if "against: " + n in times):
            ratios = [statistics.median(v[clock] for v in times[name])
                      / statistics.median(v[clock] for v in times["against: " + name])
                      for clock in (0, 1)]
            print(f"    {name:40s} {ratios[0]:5.2f}  {ratios[1]:5.2f}")


if __name__ == "__main__":
    main()
