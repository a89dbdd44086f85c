"""The sweep's progress line: its ETA is within 2x of the time actually left once 10 % of
the runs are in, even after a long start (the cluster, the compiles), and its counter
starts at the runs a resumed sweep already holds. A fake clock drives it: no wall time."""

from __future__ import annotations

import io
import re

import pytest

import rftc.sweeps.engine as sweep_module
from rftc.sweeps.engine import SweepProgress


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _eta(line: str) -> float | None:
    found = re.search(r"ETA (\d+) s", line)
    return float(found.group(1)) if found else None


@pytest.mark.parametrize("setup", [0.0, 30.0, 300.0])
def test_the_eta_after_a_tenth_of_the_runs_is_within_twice_the_time_left(monkeypatch, setup):
    clock = Clock()
    monkeypatch.setattr(sweep_module.time, "perf_counter", clock)
    monkeypatch.setenv("RFTC_PROGRESS", "lines")
    total, per_run, batch = 100, 1.1, 2  # two workers: rows come two at a time, 1.1 s per run
    progress = SweepProgress(total, 0, stream=io.StringIO())
    clock.now = setup  # the cluster's start and the compiles, before the first rows
    for k in range(0, total, batch):
        clock.now += per_run * batch
        progress.update([{"samples": 10}] * batch)
        if k + batch >= total // 10:
            left = (total - progress.done) * per_run
            eta = _eta(progress.line(clock.now))
            if progress.done < total:
                assert eta is not None and left / 2 <= eta <= 2 * left, (progress.done, eta, left)


def test_a_resumed_sweep_counts_on_from_the_runs_it_holds(monkeypatch):
    monkeypatch.setenv("RFTC_PROGRESS", "lines")
    progress = SweepProgress(40, 30, stream=io.StringIO())
    progress.update([{"samples": 10}] * 2)
    assert progress.line().startswith("rftc sweep: 32/40 runs")
