"""The dlcc command line: `main` and `build_parser` (the console script is dlcc.cli:main).

Exit status: 0 success; 2 bad input (the message names file, field, value and rule);
3 a simulation diverged; 4 the compiled kernel cannot be loaded (the message says what to
reinstall); 5 the optimal-control problem was not solved (IPOPT's status says why); 141 the
output's reader left (`dlcc robots | head`: quietly, as a shell's SIGPIPE); 130
interrupted (Ctrl-C at any moment: one line, no traceback; once the results are published,
the line names their folder and says the figures were not drawn).

The package: `parser` (the arguments, one row per command), `skeleton` (the one skeleton of
every result-producing command, the output-folder policy and what a Ctrl-C says),
`commands/` (each command a small function). Only the running command's modules are
imported, and those import what they compute with inside their functions, so start-up is
short and an early Ctrl-C is caught too. Each command passes the stages of dlcc.stages
(loading, simulating, writing, published, drawing).
"""

from __future__ import annotations

import os
import signal
import sys
import warnings
from importlib import import_module

from dlcc.cli.parser import build_parser, command_of
from dlcc.cli.skeleton import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_NO_KERNEL,
    EXIT_NOT_SOLVED,
    FOLDER_SUFFIX,
    PUBLISHING,
    interrupted_line,
    published_folder,
)
from dlcc.errors import GeneratedCacheUnusable, InputError, KernelUnavailable, UnreachableError
from dlcc.stages import reach

# public helpers of the commands, by the module that defines them (imported on first use)
_LAZY = {
    "PAPER_IK_TABLE": "dlcc.cli.commands.robot", "print_ik_table": "dlcc.cli.commands.robot",
    "inspect_lines": "dlcc.cli.commands.robot", "animation_frames": "dlcc.cli.commands.runs",
    "run_capacity": "dlcc.cli.commands.results",
}

__all__ = ["EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_INTERRUPTED", "EXIT_NOT_SOLVED",
           "EXIT_NO_KERNEL", "FOLDER_SUFFIX", "build_parser", "interrupted_line", "main",
           "published_folder", *_LAZY]


def __getattr__(name: str):
    """A command's public helper (inspect_lines, ...), its module imported on first use."""
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'dlcc.cli' has no attribute {name!r}")


# The BLAS thread pool: dlcc's matrices are small (a law's 6-12 rows, a step's), so OpenBLAS's
# threads only cost CPU (0.07-0.1 s to start in each process, measured on `capacity
# paper-ptp --no-plots`: 0.37 -> 0.27 s) and oversubscribe the cores beside --workers
# processes. One thread, unless the user chose (a variable below set) or the command solves
# large least squares (identify's stacked regressor: QR of 60,000 x 78 1.4x faster on 2).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
LARGE_LINEAR_ALGEBRA = ("excitation", "identify")


def _one_blas_thread(command: str | None) -> None:
    """Ask for one BLAS thread (see BLAS_THREAD_VARIABLES) before numpy loads OpenBLAS; a
    process whose numpy is loaded already keeps its pool and its environment."""
    if ("numpy" in sys.modules or command in LARGE_LINEAR_ALGEBRA
            or any(name in os.environ for name in BLAS_THREAD_VARIABLES)):
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"  # inherited by --workers processes too


def _quiet_stdout() -> None:
    """The rest of the output (and the interpreter's last flush) into /dev/null: its reader
    is gone, and saying so would be a second broken pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is no file (a caller in Python replaced it)
        pass


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"dlcc: warning: {message}", file=sys.stderr)


def _interrupted_on_exit(signum, frame) -> None:
    """Ctrl-C after the command finished (interpreter shut-down): leave quietly."""
    os._exit(EXIT_INTERRUPTED)


def main(argv: list[str] | None = None) -> int:
    """Run the dlcc command line on argv (default sys.argv[1:]); the exit status."""
    # no folder published yet (main may run several times in a process); a list's own
    # clear(), no Python call, so a Ctrl-C cannot land before the try
    PUBLISHING.clear()
    try:
        reach("importing")
        words = sys.argv[1:] if argv is None else argv
        _one_blas_thread(command_of(words))
        args = build_parser(only=command_of(words)).parse_args(argv)
        warnings.showwarning = _show_warning
        return args.run(args)
    except (InputError, UnreachableError) as exc:
        print(f"dlcc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader of the output left (`dlcc robots | head`)
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # a file system or network failure outside dlcc's own checks
        print(f"dlcc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(interrupted_line(), file=sys.stderr)
        return EXIT_INTERRUPTED
    except GeneratedCacheUnusable as exc:  # engine = "generated" on a cache it may not load
        print(f"dlcc: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KernelUnavailable as exc:
        print(f"dlcc: error: {exc}", file=sys.stderr)
        return EXIT_NO_KERNEL
    finally:
        if argv is None:  # the console script, not a caller in Python: exit cleanly on Ctrl-C
            signal.signal(signal.SIGINT, _interrupted_on_exit)
