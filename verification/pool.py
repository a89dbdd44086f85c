"""One small process pool for independent runs: ordered results on every core rftc may use.

The runs of a build (the two verifications, the experiments, the two bisections, the
linear prediction, the figures) share nothing, and each is pure Python over CasADi or
matplotlib, so threads would serialise on the GIL. A pool of worker processes forked from
the caller (where the platform can fork: nothing is re-imported, and caches built so far
come along) runs them side by side; results come back in the order asked for, so the
output does not depend on which worker finished first.

``workers = 1`` runs everything in the calling process, in order: the same results
without a pool (and the way to debug a task). The default is ``RFTC_WORKERS`` when set,
else the cores this process may use, at most MAX_DEFAULT_WORKERS.

Plain interface, for any caller (the sweep engine too)::

    with Pool() as pool:
        lengths = pool.map(len, ["a", "bb"])  # [1, 2]
        future = pool.submit(sum, [1, 2])  # future.result() == 3

Functions and their arguments must be picklable (module-level functions, partials of them).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from types import TracebackType
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

MAX_DEFAULT_WORKERS = 2  # a build has ~a dozen tasks of 0.1-1.5 s: two workers take most of the gain
WORKERS_ENV = "RFTC_WORKERS"


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_workers() -> int:
    """``RFTC_WORKERS`` when set (an integer ≥ 1), else min(cores, MAX_DEFAULT_WORKERS)."""
    text = os.environ.get(WORKERS_ENV, "").strip()
    if text:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            from rftc.designer.errors import SpecError

            raise SpecError(WORKERS_ENV, "must be an integer of at least 1", text)
        return value
    return max(1, min(available_cores(), MAX_DEFAULT_WORKERS))


class _InProcess(Executor):
    """An executor that runs each task when it is submitted, in the calling process."""

    def submit(self, fn: Callable[..., R], /, *args: Any, **kwargs: Any) -> Future[R]:
        future: Future[R] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller by future.result(), as a pool would
            future.set_exception(exc)
        return future


def _context() -> multiprocessing.context.BaseContext:
    return multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)


class Pool:
    """Worker processes (or the calling process alone) with ``map`` and ``submit``."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else max(1, int(workers))
        self._executor: Executor = _InProcess() if self.workers == 1 else ProcessPoolExecutor(self.workers, mp_context=_context())

    def submit(self, fn: Callable[..., R], /, *args: Any) -> Future[R]:
        """Start ``fn(*args)``; its result (or its exception) is ``future.result()``."""
        return self._executor.submit(fn, *args)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        """``[fn(item) for item in items]``, the items spread over the workers, in order."""
        return [f.result() for f in [self._executor.submit(fn, item) for item in items]]

    def close(self, wait: bool = True) -> None:
        """Stop the workers once their tasks are done (``wait``), or at once; tasks not yet
        started are cancelled."""
        if not wait:  # a task that failed to pickle can leave the executor waiting on it forever
            processes = getattr(self._executor, "_processes", None) or {}
            for process in list(processes.values()):
                process.terminate()
        self._executor.shutdown(wait=wait, cancel_futures=True)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close(wait=exc is None)  # on an error, do not wait for the tasks still running


def call(task: Callable[[], R]) -> R:
    """``task()``: maps a list of prepared calls (``functools.partial``) over a pool."""
    return task()


@contextmanager
def shared(pool: Pool | None) -> Iterator[Pool]:
    """``pool`` itself when given (left open), else a fresh default pool closed afterwards."""
    if pool is not None:
        yield pool
        return
    with Pool() as own:
        yield own
