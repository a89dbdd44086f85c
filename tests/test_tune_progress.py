"""rftc tune's progress (``rftc.tuning.progress``): one counter per phase with its total fixed at
the phase's start, never going back, and an ETA within 2x of the time left once 10 % of the
phase is done. On a fake clock: no test here depends on how fast the machine is."""

from __future__ import annotations

import io

import pytest

from rftc.tuning.progress import PhaseProgress


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _phase(progress: PhaseProgress, clock: Clock, stage: str, trials: int, k: int, cost: float, startup: float) -> list[tuple[float, float]]:
    """Run one phase the way the Tuner and the engine report it: per batch of 4 trials the
    Tuner's count, then each trial's K rows after its compile and runs (``cost`` seconds a trial;
    ``startup`` more for the phase's first, as the first plant compile of a worker). Returns
    (ETA, true time left) at each row past 10 % of the phase's runs."""
    total = trials * k
    finish = clock.now + startup + trials * cost  # when the phase's last row comes in
    checks = []
    for first in range(0, trials, 4):
        progress(stage, first * k, total)
        for t in range(first, min(first + 4, trials)):
            clock.now += cost + (startup if t == 0 else 0.0)
            progress.rows(k)
            if progress.done >= 0.1 * total and progress.done < total:
                checks.append((progress.eta(), finish - clock.now))
    progress(stage, total, total)
    return checks


def test_each_phase_has_a_fixed_total_and_an_eta_within_2x_after_10_percent():
    clock, log = Clock(), io.StringIO()
    progress = PhaseProgress("rftc tune", stream=log, clock=clock)
    # the default budget's phases: 24 TPE and 16 CMA-ES trials per family, K = 4; then 70 fresh re-runs of 8
    checks = _phase(progress, clock, "linear search", 24, 4, 1.0, 3.0)
    checks += _phase(progress, clock, "linear refinement", 16, 4, 1.0, 0.0)
    checks += _phase(progress, clock, "finite-time search", 24, 4, 1.3, 0.0)  # finite-time trials cost a little more
    checks += _phase(progress, clock, "finite-time refinement", 16, 4, 1.3, 0.0)
    checks += _phase(progress, clock, "fresh re-runs", 16, 35, 2.0, 2.0)
    assert len(checks) > 50
    for eta, left in checks:
        assert eta is not None and 0.5 * left <= eta <= 2 * left, (eta, left)
    lines = log.getvalue().splitlines()
    totals: dict[str, set[str]] = {}
    for line in lines:
        stage, counts = line.removeprefix("rftc tune: ").split(": ")[:2]
        totals.setdefault(stage, set()).add(counts.split()[0].split("/")[1])
    assert totals == {
        "linear search": {"96"},
        "linear refinement": {"64"},
        "finite-time search": {"96"},
        "finite-time refinement": {"64"},
        "fresh re-runs": {"560"},
    }  # one total per phase, the one it started with


def test_an_eta_over_the_whole_tune_would_fail_the_2x_rule():
    """The check above can fail: the second phase's ETA taken at the rate since the tune began
    (the first phase's slow start and its other cost included) is off by more than 2x."""
    clock = Clock()
    progress = PhaseProgress(stream=io.StringIO(), clock=clock)
    _phase(progress, clock, "linear search", 24, 4, 1.0, 60.0)  # a minute of start-up
    begun, before = clock.now, progress.runs
    checks = _phase(progress, clock, "linear refinement", 16, 4, 1.0, 0.0)
    assert all(0.5 * left <= eta <= 2 * left for eta, left in checks)
    whole = (clock.now - progress.began) / progress.runs  # the whole tune's seconds per run
    assert whole * 16 * 4 > 2 * (clock.now - begun)  # at the tune's rate this phase would look twice as long
    assert progress.runs - before == 64


def test_a_counter_never_goes_back_or_past_its_total():
    clock, log = Clock(), io.StringIO()
    progress = PhaseProgress(stream=log, clock=clock)
    progress("linear search", 0, 8)
    clock.now += 2
    progress.rows(4)
    progress("linear search", 0, 8)  # a smaller count (a trial the spec refused ran nothing): kept at 4
    assert progress.done == 4
    clock.now += 2
    progress.rows(40)  # more rows than the phase has left
    assert progress.done == 8
    assert progress.line().endswith("8/8 runs (100 %), done")
    progress("fresh re-runs", 0, 10)
    assert progress.done == 0 and progress.total == 10 and progress.eta() is None


@pytest.mark.parametrize("stage", ["linear search", "fresh re-runs"])
def test_a_resumed_phase_starts_its_counter_where_the_tune_left_it(stage):
    clock = Clock()
    progress = PhaseProgress(stream=io.StringIO(), clock=clock)
    progress(stage, 60, 96)  # a resume: 15 of 24 trials told before
    clock.now += 10
    progress.rows(12)
    assert progress.done == 72
    assert progress.eta() == pytest.approx(24 * 10 / 12)  # its own rate since the resume, not 72 runs in 10 s
