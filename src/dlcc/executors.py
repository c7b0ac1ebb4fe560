"""Where independent evaluations run: in this process, in local processes, or on Dask.

All executors expose ``map(function, items) -> list`` preserving order, and are context
managers. The function and items must be picklable for the process and Dask executors.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor

from dlcc.errors import InputError


class SerialExecutor:
    """Runs everything in this process, in order."""

    workers = 1

    def map(self, function: Callable, items: Iterable) -> list:
        return [function(item) for item in items]

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        return None


def _ignore_interrupts() -> None:
    """Workers leave Ctrl-C to the parent, which stops the search and keeps what finished."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ProcessExecutor:
    """A pool of local worker processes (fork start: workers inherit the loaded modules)."""

    def __init__(self, workers: int):
        self.workers = workers
        context = multiprocessing.get_context(
            "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                        initializer=_ignore_interrupts)

    def map(self, function: Callable, items: Iterable) -> list:
        return list(self.pool.map(function, items))

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Tasks on a dask.distributed cluster given by its scheduler address (tcp://host:port)."""

    def __init__(self, scheduler: str):
        from distributed import Client

        try:
            self.client = Client(scheduler, timeout=30)
        except OSError as exc:  # unreachable: a message (CLI exit 2), not a traceback
            raise InputError("command line", "--scheduler", scheduler,
                             f"cannot connect to the Dask scheduler ({exc})") from None
        self.workers = max(1, sum(self.client.nthreads().values()))

    def map(self, function: Callable, items: Iterable) -> list:
        futures = self.client.map(function, list(items), pure=False)
        try:
            return self.client.gather(futures)
        except BaseException:
            self.client.cancel(futures)
            raise

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.client.close()


def make_executor(workers: int = 1, scheduler: str | None = None):
    """Dask when a scheduler address is given, else local processes (serial for 1 worker)."""
    if scheduler:
        return DaskExecutor(scheduler)
    if workers <= 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
