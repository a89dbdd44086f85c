"""The sweep engine: design points × realisations on a Dask cluster, rows as they finish.

Dask's ``distributed`` schedules everything: a LocalCluster with one single-threaded
worker process per core by default, or an existing cluster (``scheduler="tcp://HOST:PORT"``;
its workers need rftc installed). Each design point is one compile task, whose result
(the shared object's bytes) feeds the point's run tasks; a run task holds a batch of
realisations, because one run costs tens of milliseconds and a task's overhead a few.
A worker that dies takes its tasks with it and the scheduler runs them again elsewhere;
rows are written by this process alone, once per finished task, so none is lost or
written twice.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from typing import TextIO

from rftc.designer.errors import SpecError
from rftc.sweeps.plan import PointSpec
from rftc.verification.pool import Pool, call
from rftc.verification.studies.sweep_runs import DRAWS, Point, compile_key, compile_point, run_batch

Rows = list[dict[str, object]]
#: Samples a run task aims at: ~0.2 s of C in the loop, far above a task's few ms of overhead.
TASK_SAMPLES = 400_000


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _quiet_worker() -> None:
    logging.getLogger("distributed").setLevel(logging.CRITICAL)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[object]:
    """A ``distributed.Client``: on ``scheduler`` when given, else on a fresh LocalCluster.

    The LocalCluster keeps its scratch files (``local_directory``) in a temporary
    folder that is removed afterwards, never in the working directory.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        from rftc.sweeps.scheduler import CONNECT_SECONDS, HANDSHAKE_SECONDS

        try:
            client = Client(scheduler, timeout=CONNECT_SECONDS + HANDSHAKE_SECONDS)
        except (OSError, TimeoutError) as exc:  # checked by probe_scheduler, but it may have gone since
            raise SpecError("--scheduler", f"cannot connect ({exc})", scheduler) from None
        with client:
            yield client
        return
    with tempfile.TemporaryDirectory(prefix="rftc-dask-") as scratch:
        cluster = LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            local_directory=scratch,
            dashboard_address=":0",  # a free port: None still serves on 8787, which another cluster may hold
            silence_logs=logging.ERROR,
        )
        try:
            with Client(cluster) as client:
                # each worker process logs CRITICAL only: a worker whose heartbeat meets the
                # scheduler closing at the end logs a CommClosedError traceback at ERROR
                # (attack round 2: on a busy machine a finished sweep, exit 0, ended on 30
                # lines of it). A task's own error reaches the client as an exception.
                client.run(_quiet_worker)
                yield client
        finally:
            cluster.close()


class SweepProgress:
    """Progress with an ETA on stderr, at most one line a second (and the last one)."""

    def __init__(self, total: int, done: int, label: str = "rftc sweep", stream: TextIO | None = None) -> None:
        self.total, self.done, self.label = total, done, label
        self.stream = stream or sys.stderr
        self.start = self.last = time.perf_counter()
        self.runs = self.samples = 0
        self.first: tuple[float, int] | None = None  # (time, runs) when the first rows came in
        from rftc.output.bars import bar

        self.bar = bar(total or None, label, initial=done, unit="run", stream=stream)  # a terminal: tqdm; a log: the lines below

    def update(self, rows: Rows) -> None:
        if self.first is None:
            self.first = (time.perf_counter(), len(rows))
        self.runs += len(rows)
        self.done += len(rows)
        self.samples += sum(int(r["samples"]) for r in rows)  # type: ignore[call-overload]
        if self.bar is not None:
            self.bar.update(len(rows))
            if self.done >= self.total:
                self.bar.close()
            return
        now = time.perf_counter()
        if now - self.last >= 1.0 or self.done >= self.total:
            self.last = now
            self.stream.write(self.line(now) + "\n")
            self.stream.flush()

    def line(self, now: float | None = None) -> str:
        now = now or time.perf_counter()
        elapsed = max(now - self.start, 1e-9)
        rate = self.runs / elapsed
        left = self.total - self.done
        # The ETA's rate counts from the first rows on: the time before them is the cluster's
        # start and the compiles, which the runs left do not pay again (counted from the start,
        # a sweep's first ETA said 958 s for a job of 110 s).
        steady = None
        if self.first is not None and now - self.first[0] > 1e-3 and self.runs > self.first[1]:
            steady = (self.runs - self.first[1]) / (now - self.first[0])
        eta = "done" if not left else f"ETA {left / steady:.0f} s" if steady else "ETA ?"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return f"{self.label}: {self.done}/{self.total} runs ({pct:.0f} %), {rate:.1f} runs/s, {self.samples / elapsed:.3g} samples/s, {eta}"

    @property
    def seconds(self) -> float:
        return time.perf_counter() - self.start


@dataclass(frozen=True)
class Work:
    """The runs still to do: for each point, the realisations it lacks."""

    points: Sequence[PointSpec]
    pending: dict[int, list[int]]  # point index -> realisations
    experiment: int
    seed: int
    traces: bool = False  # rows carry their runs' time series (``sweep_runs.TRACE``)

    @property
    def runs(self) -> int:
        return sum(len(v) for v in self.pending.values())


def batch_size(samples_per_run: int, realisations: int) -> int:
    """Realisations per run task: about TASK_SAMPLES samples, at least one run."""
    return max(1, min(realisations, math.ceil(TASK_SAMPLES / max(samples_per_run, 1))))


def _points(work: Work) -> dict[int, Point]:
    by_index = {p.index: p for p in work.points}
    points = {}
    for index in sorted(work.pending):
        spec_point = by_index[index]
        draws = tuple(d for d in DRAWS if d not in spec_point.fixed_sensor)
        points[index] = Point(spec_point.spec, work.experiment, spec_point.gain_factor, draws, work.traces)
    return points


class PoolWork:
    """:func:`run_work` on rftc's own process pool (``verification/pool.py``) instead of Dask,
    for a run on this machine that cannot afford a cluster's start-up (``rftc build``), in
    two rounds a caller can interleave with other tasks: the compiles, then the batches.

    Points whose compile would be the same (``compile_key``) share one compile. Each row is
    a function of its (point, realisation) alone, so the rows are those Dask would give.
    """

    def __init__(self, work: Work, batch: int) -> None:
        self.work, self.batch = work, batch
        self.points = _points(work)
        self.keys = {index: compile_key(point) for index, point in self.points.items()}
        self._first = {key: index for index, key in reversed(list(self.keys.items()))}  # the first point of each key

    def start_plant_objects(self) -> None:
        """Start compiling, in the background, the plant's C of every model the compiles
        link (the costliest part of a compile); workers forked meanwhile wait for it."""
        from rftc.verification.experiments import rig_plant
        from rftc.verification.harness.build import start_plant_object

        for i in self._first.values():
            start_plant_object(rig_plant(self.points[i].spec).model)

    def compile_tasks(self) -> list[Callable[[], bytes | None]]:
        return [partial(compile_point, self.points[i]) for i in self._first.values()]

    def batch_tasks(self, compiled: Sequence[bytes | None]) -> list[tuple[int, Callable[[], Rows]]]:
        """(point index, task) per batch, given the compile tasks' results in their order."""
        objects = dict(zip(self._first, compiled))
        out = []
        for index, realisations in sorted(self.work.pending.items()):
            for start in range(0, len(realisations), self.batch):
                chunk = realisations[start : start + self.batch]
                out.append((index, partial(run_batch, self.points[index], objects[self.keys[index]], chunk, self.work.seed)))
        return out


def with_point(index: int, rows: Rows) -> Rows:
    return [{"point": index, **row} for row in rows]


def run_work_on_pool(pool: Pool, work: Work, on_rows: Callable[[Rows], None], batch: int) -> None:
    """:func:`run_work` on ``pool`` (see :class:`PoolWork`); rows reach ``on_rows`` task by task."""
    plan = PoolWork(work, batch)
    tasks = plan.batch_tasks(pool.map(call, plan.compile_tasks()))
    futures = [(index, pool.submit(call, task)) for index, task in tasks]
    for index, fut in futures:
        on_rows(with_point(index, fut.result()))


def run_work(client: object, work: Work, on_rows: Callable[[Rows], None], batch: int) -> None:
    """Submit every pending run to ``client`` and pass each finished task's rows to ``on_rows``.

    Rows carry ``point`` besides what :func:`run_batch` returns. Raises the first task's
    error (after cancelling the rest).
    """
    from distributed import as_completed

    futures, owner = [], {}
    by_index = {p.index: p for p in work.points}
    for index, realisations in sorted(work.pending.items()):
        spec_point = by_index[index]
        draws = tuple(d for d in DRAWS if d not in spec_point.fixed_sensor)
        point = Point(spec_point.spec, work.experiment, spec_point.gain_factor, draws, work.traces)
        compiled = client.submit(compile_point, point, pure=False, key=f"compile-{index}-{os.getpid()}-{time.time_ns()}")  # type: ignore[attr-defined]
        for start in range(0, len(realisations), batch):
            chunk = realisations[start : start + batch]
            fut = client.submit(run_batch, point, compiled, chunk, work.seed, pure=False)  # type: ignore[attr-defined]
            owner[fut.key] = index
            futures.append(fut)
    if not futures:
        return
    try:
        for fut in as_completed(futures):
            rows = fut.result()
            on_rows([{"point": owner[fut.key], **row} for row in rows])
    except BaseException:
        client.cancel(futures)  # type: ignore[attr-defined]
        raise
