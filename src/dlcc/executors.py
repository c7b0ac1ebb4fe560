"""Where independent evaluations run: in this process, on threads, in local processes, or on Dask.

Threads pay off because the compiled loop releases the GIL (only its Python set-up and metrics
are serialised); processes suit the Python engine and the MuJoCo plant.

All executors expose ``map(function, items) -> list`` and ``imap(function, items)``, an
iterator over the results as they become ready in order (all items are submitted at once, so
workers never wait for a slow neighbour), and are context managers. The function and items
must be picklable for the process and Dask executors.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

from dlcc.errors import InputError


class SerialExecutor:
    """Runs everything in this process, in order."""

    workers = 1

    def map(self, function: Callable, items: Iterable) -> list:
        return [function(item) for item in items]

    def imap(self, function: Callable, items: Iterable) -> Iterator:
        return (function(item) for item in items)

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
        return list(self.imap(function, items))

    def imap(self, function: Callable, items: Iterable) -> Iterator:
        futures = [self.pool.submit(function, item) for item in items]
        try:
            for future in futures:
                yield future.result()
        finally:  # Ctrl-C or an early stop: drop what has not started
            for future in futures:
                future.cancel()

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

    def imap(self, function: Callable, items: Iterable) -> Iterator:
        return self.pool.map(function, items)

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
        return list(self.imap(function, items))

    def imap(self, function: Callable, items: Iterable) -> Iterator:
        futures = self.client.map(function, list(items), pure=False)
        try:
            for future in futures:
                yield future.result()
        finally:
            self.client.cancel(futures)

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
