"""The checks of ``rftc verify``: compiled C against the CasADi reference, one design.

Tolerances and what they mean (README, "rftc verify"):

- One-sample replay (REPLAY_RTOL = 1e-9). Before each sample the C state is set to the
  reference's x̂_k; u_k is compared relative to max|u_ref| and the step x̂_{k+1} − x̂_k of
  each component relative to that component's largest step. Nothing can accumulate, so a
  correct C differs by round-off only (~1e-14); a gain off by 1e-6 shows as ~1e-6.
- Free-running replay (FREE_RTOL = 1e-6). The C runs its own x̂ from init on the
  recorded y_k, r_k. With y recorded, a shift of ξ̂_0 is cancelled by u in the x̂_{n−1}
  equation, so nothing corrects it: round-off in ξ̂ is integrated up to m−1 times and
  grows with time (~3e-9 for the paper's design over 60 000 samples). A gross check.
- Closed loop (TRAJ_ATOL = 1e-6 rad, BAND_RTOL = 1 %). The finite-time loop is not
  Lipschitz at zero error, so round-off differences of 1e-16 grow to ~1e-8 rad (also
  seen between plant substep counts); 1e-6 rad leaves a margin of ~50.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from verification.cbuild import CLibrary
from verification.closedloop import Trajectory
from verification.cloop import c_closed_loop, replay, replay_sync
from verification.experiments import error_band
from verification.plants import Plant
from verification.closedloop import Signals

REPLAY_RTOL = 1e-9
FREE_RTOL = 1e-6
TRAJ_ATOL = 1e-6  # rad
BAND_RTOL = 1e-2


@dataclass(frozen=True)
class Check:
    """One row of the verify table; ``value`` None for a yes/no check."""

    design: str
    name: str
    value: float | None
    tolerance: float | None
    passed: bool
    note: str = ""


@dataclass
class DesignReport:
    """All checks of one design plus timings (s) and the error bands (deg)."""

    name: str
    source: str
    checks: list[Check] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    band_ref: tuple[float, float] = (float("nan"), float("nan"))
    band_c: tuple[float, float] = (float("nan"), float("nan"))

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def max_rel(a: np.ndarray, b: np.ndarray, scale: np.ndarray | float) -> np.ndarray:
    """max_k |a − b| / scale, per column; inf where either side is not finite."""
    d = np.abs(np.asarray(a, float) - np.asarray(b, float))
    d = np.where(np.isfinite(d), d, np.inf)
    scale = np.where(np.asarray(scale) > 0, scale, np.finfo(float).tiny)
    return d.max(axis=0) / scale


def _within(name: str, label: str, value: float, tol: float, note: str = "") -> Check:
    return Check(name, label, float(value), tol, bool(value <= tol), note)


def _worst(values: np.ndarray, n: int) -> tuple[float, str]:
    labels = [f"x^_{i}" for i in range(n)] + [f"xi^_{j}" for j in range(len(values) - n)]
    i = int(np.argmax(values))
    return float(values[i]), f"worst {labels[i]}"


def replay_checks(name: str, lib: CLibrary, ref: Trajectory, report: DesignReport) -> list[Check]:
    """One-sample and free-running replay of the reference's (y_k, r_k)."""
    sync = replay_sync(lib, ref.y, ref.r, ref.xhat, ref.u)
    free = replay(lib, ref.y, ref.r)
    report.timings["C replay"] = free.seconds
    steps_ref = np.diff(ref.xhat, axis=0)
    steps_c = sync.xhat[:-1] - ref.xhat[:-1]
    u_max = float(np.abs(ref.u).max())
    step_dev, step_note = _worst(max_rel(steps_c, steps_ref, np.abs(steps_ref).max(axis=0)), ref.n)
    free_x, free_note = _worst(max_rel(free.xhat, ref.xhat, np.abs(ref.xhat).max(axis=0)), ref.n)
    free_dev = max(free_x, float(max_rel(free.u, ref.u, u_max)))
    return [
        _within(name, "replay u, one sample", float(max_rel(sync.u, ref.u, u_max)), REPLAY_RTOL, "rel. to max|u|"),
        _within(name, "replay x^ step, one sample", step_dev, REPLAY_RTOL, f"rel. to max step; {step_note}"),
        _within(name, "replay free-running u, x^", free_dev, FREE_RTOL, f"rel. to max; {free_note}"),
    ]


def closed_loop_checks(name: str, lib: CLibrary, plant: Plant, signals: Signals, ref: Trajectory, window: tuple[float, float], report: DesignReport) -> list[Check]:
    """C in the loop against the same plant: trajectory and error band."""
    run = c_closed_loop(lib, plant, signals)
    report.timings["C closed loop"] = run.seconds
    dq = float(max_rel(run.q, ref.q, 1.0))
    report.band_ref, report.band_c = error_band(ref, window), error_band(run, window)
    lo_r, hi_r = report.band_ref
    lo_c, hi_c = report.band_c
    width = max(abs(lo_r), abs(hi_r))
    band_dev = max(abs(lo_c - lo_r), abs(hi_c - hi_r)) / width if width > 0 else float("inf")
    if not np.isfinite(band_dev):
        band_dev = float("inf")
    return [
        _within(name, "closed loop max|q_C - q_ref|", dq, TRAJ_ATOL, "rad"),
        _within(name, "closed loop error band", band_dev, BAND_RTOL, f"rel.; over t in [{window[0]:g}, {window[1]:g}] s"),
    ]


def api_checks(name: str, lib: CLibrary, ref: Trajectory, samples: int = 200) -> list[Check]:
    """law + observe reproduce step; a non-finite y or r holds x̂, returns the last u, flags it."""
    if not lib.layout_ok:
        return [Check(name, "C API (state layout)", None, None, False, f"sizeof({lib.prefix}_state) differs from the documented struct")]
    a, b = lib.init(ref.y[0]), lib.init(ref.y[0])
    worst = 0.0
    u_max = max(float(np.abs(ref.u).max()), np.finfo(float).tiny)
    for k in range(min(samples, ref.y.size)):
        r = list(ref.r[k])
        u_law = lib.law(a, r)
        lib.observe(a, ref.y[k], u_law)
        u_step = lib.step(b, ref.y[k], r)
        worst = max(worst, abs(u_law - u_step) / u_max, *(abs(p - q) / max(abs(q), 1e-300) for p, q in zip(a.xhat, b.xhat)))
    held, last_u = list(b.xhat), b.u
    k = min(samples, ref.y.size - 1)
    ok = lib.step(b, float("nan"), list(ref.r[k])) == last_u and list(b.xhat) == held and b.fault == 1 and b.faults == 1
    ok = ok and lib.step(b, ref.y[k], [float("inf")] * (lib.n + 1)) == last_u and list(b.xhat) == held and b.faults == 2
    lib.step(b, ref.y[k], list(ref.r[k]))
    ok = ok and b.fault == 0 and b.faults == 2
    return [
        _within(name, "law + observe = step", worst, REPLAY_RTOL, f"first {samples} samples"),
        Check(name, "non-finite y or r: hold, last u, flag", None, None, bool(ok), "fault = 1, faults counted"),
    ]
