"""``rftc tune``'s progress: one named counter per phase, its total fixed when the phase starts.

The phases are the families' searches and refinements (their trials' runs: trials × K ×
the plants of the uncertainty set) and the fresh re-runs (known once the fronts are). On a
terminal each phase is its own tqdm bar (``rftc.output.bars``); in a log, one line a second per
phase and its last. A counter only goes up: the Tuner's reports (trials told) and the rows
coming in both move it, never past the phase's total and never back. The ETA of a phase is
its runs left over its own rate since the phase started (every run of a phase costs about
the same: one compile and K runs per trial), so it needs no other phase's history.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from rftc.output.bars import bar


class PhaseProgress:
    """The Tuner's ``progress(stage, done, total)`` (in runs) and the engine's rows, as phase counters."""

    def __init__(self, label: str = "rftc tune", stream: TextIO | None = None, clock: Callable[[], float] = time.perf_counter) -> None:
        self.label, self.stream, self.clock = label, stream or sys.stderr, clock
        self.began = clock()
        self.stage: str | None = None
        self.total = self.done = self.first = 0
        self.start = self.last = self.began
        self.bar: Any = None
        self.runs = 0  # rows seen, over every phase

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage != self.stage:
            self.close()
            self.stage, self.total, self.done, self.first = stage, total, min(done, total), min(done, total)
            self.start = self.last = self.clock()
            self.bar = bar(total, f"{self.label}: {stage}", initial=self.done, unit="run", stream=self.stream)
            return
        self._advance(done - self.done)

    def rows(self, count: int) -> None:
        """``count`` rows came in (runs of the current phase)."""
        self.runs += count
        self._advance(count)

    def _advance(self, count: int) -> None:
        count = max(0, min(count, self.total - self.done))
        if not count:
            return
        self.done += count
        if self.bar is not None:
            self.bar.update(count)
            return
        now = self.clock()
        if now - self.last >= 1.0 or self.done >= self.total:
            self.last = now
            self.stream.write(self.line(now) + "\n")
            self.stream.flush()

    def eta(self, now: float | None = None) -> float | None:
        """Seconds left in the current phase at its own rate so far; None before its first run."""
        now = self.clock() if now is None else now
        ran = self.done - self.first
        if ran <= 0 or now <= self.start:
            return None
        return (self.total - self.done) * (now - self.start) / ran

    def line(self, now: float | None = None) -> str:
        eta = self.eta(now)
        pct = 100.0 * self.done / self.total if self.total else 100.0
        tail = "done" if self.done >= self.total else "ETA ?" if eta is None else f"ETA {eta:.0f} s"
        return f"{self.label}: {self.stage}: {self.done}/{self.total} runs ({pct:.0f} %), {tail}"

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    @property
    def seconds(self) -> float:
        return self.clock() - self.began
