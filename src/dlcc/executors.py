"""Where independent evaluations run: in this process, on threads, in local processes, or on Dask.

Threads pay off because the compiled loop releases the GIL (only its Python set-up and metrics
are serialised); processes suit the Python engine and the MuJoCo plant.

All executors expose ``map(function, items) -> list`` preserving order, and are context
managers. The function and items must be picklable for the process and Dask executors.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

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


class ThreadExecutor:
    """A pool of threads in this process (each thread keeps its own Pinocchio workspaces)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="dlcc")

    def map(self, function: Callable, items: Iterable) -> list:
        futures = [self.pool.submit(function, item) for item in items]
        try:
            return [future.result() for future in futures]
        except BaseException:  # Ctrl-C: drop what has not started, let running ones finish
            for future in futures:
                future.cancel()
            raise

    def __enter__(self) -> ThreadExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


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


EXECUTORS = ("processes", "threads")  # local kinds; Dask is chosen by a scheduler address


def make_executor(workers: int = 1, scheduler: str | None = None, kind: str = "processes"):
    """Dask when a scheduler address is given, else local processes or threads (serial for 1)."""
    if scheduler:
        return DaskExecutor(scheduler)
    if workers <= 1:
        return SerialExecutor()
    if kind not in EXECUTORS:
        raise ValueError(f"unknown executor {kind!r}; expected one of {', '.join(EXECUTORS)}")
    return ThreadExecutor(workers) if kind == "threads" else ProcessExecutor(workers)
