"""The checks of ``rftc verify``: compiled C against the CasADi reference, one design.

Tolerances and what they mean (README, "rftc verify"):

- One-sample replay (1e-9). Before each sample the C state is set to the reference's
  x̂_k; u_k is compared relative to max|u_ref| and the step x̂_{k+1} − x̂_k of each
  component relative to that component's largest step. Nothing can accumulate, so a
  correct double C differs by round-off only (~1e-14); a gain off by 1e-6 shows as ≥1e-8.
- Free-running replay (1e-6). The C runs its own x̂ from init on the recorded y_k, r_k.
  With y recorded, a shift of ξ̂_0 is cancelled by u in the x̂_{n−1} equation, so nothing
  corrects it: round-off in ξ̂ is integrated up to m−1 times and grows with time (~3e-9
  for the paper's design over 60 000 samples). A gross check; information only when u
  saturates (a C whose u leaves the limit one sample apart from the reference's feeds a
  different u to its observer from then on).
- Closed loop (1e-6 in the output's model unit, rad for the manipulator; error band
  1 %), ideal sensor. The finite-time loop is not
  Lipschitz at zero error, so round-off differences of 1e-16 grow to ~2e-8 rad (the same
  spread appears between plant substep counts); 1e-6 rad leaves a margin of ~50.
- A float build cannot resolve y − x̂_0 at the observer's floor (~1e-12 rad against a
  float ulp of 7e-9 rad at 5°), so its replay is information only and its closed loop is
  held to 1e-5 rad and a 5 % band (measured: 3e-7 rad, 0.4 %).
- Some finite-time loops amplify round-off far more (a ulp becomes the size of the
  observer's chatter, ``roundoff.py``). When a free-running or closed-loop deviation
  exceeds its fixed tolerance, the reference is run again with its inputs perturbed by
  round-off and the check is held to SAFETY × that spread instead, when it is wider:
  the C is asked to agree with the reference as well as the reference agrees with
  itself. The one-sample replay is never widened.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Protocol, TypeVar

import numpy as np

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsDesign
from rftc.designer.rigs.sensors import IDEAL
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.verification.checks.implicit import residual_ratio, solve_deviation, sweep_points
from rftc.verification.experiments import CLOSED_LOOP_TOL, SUBSTEPS, Experiment, error_band, experiment_signals, ideal_sensor, rig_plant, run_experiment
from rftc.verification.harness.build import CLibrary, law_after_observe
from rftc.verification.harness.child import IsolatedLibrary, default_time_limit, isolated_library, run_in_child
from rftc.verification.harness.driver import Setup
from rftc.verification.harness.joints import JointsLibrary, compile_joints_library
from rftc.verification.harness.joints_cloop import JointsCLoop, compile_loop, reference_arm_loop
from rftc.verification.harness.joints_loop import CRun, c_run, reference_stepper
from rftc.verification.harness.joints_loop import compare as joints_compare
from rftc.verification.harness.loop import Replay, c_closed_loop, replay, replay_sync
from rftc.verification.pil.joints import board_joints_replay, build_joints_firmware
from rftc.verification.plants.model import Plant
from rftc.verification.plants.sensors import noise_sequence
from rftc.verification.reference.law import SCHEMES as REFERENCE_SCHEMES
from rftc.verification.reference.law import ChannelsReference, ReferenceScheme
from rftc.verification.reference.loop import Trajectory
from rftc.verification.reference.roundoff import SAFETY, Spread, band_deviation, max_rel

T = TypeVar("T")


#: ``pil_checks.board_checks``: a board's rows appended to the report
BoardRows = Callable[..., None]


@dataclass(frozen=True)
class Tolerances:
    replay: float | None  # None: reported, not checked
    free: float | None
    trajectory: float  # rad
    band: float


DOUBLE = Tolerances(replay=1e-9, free=1e-6, trajectory=1e-6, band=1e-2)
FLOAT = Tolerances(replay=None, free=None, trajectory=1e-5, band=5e-2)
#: Backward Euler (implicit_checks): the residual in units of its round-off bound, and the
#: one-sample replay in double (the reference's bisection and the C's Newton agree to
#: ~1e-14 where the replay's round-off allows it, README "rftc verify").
RESIDUAL_UNITS = 1.0
IMPLICIT_DOUBLE = dataclasses.replace(DOUBLE, replay=1e-12)


def solve_tolerance(design: Design) -> float:
    """The solve sweep's tolerance, relative per component. Double: 1e-12, set by the
    reference, whose bisection in ln|e| keeps ~|ln|e||·2^-53 (≤ 2e-13 over the range).
    Float: 2·(q + N + 8) units of 2^-24, the round-off of s^q (q + log2 q products of an s
    good to one unit) and of the back substitution's N sums, with a factor 2 to spare."""
    if design.spec.codegen.scalar == "double":
        return 1e-12
    q = design.spec.observer.iota.denominator
    return 2 * (q + design.N + 8) * 2.0**-24


class Order(Protocol):
    """What the replay rows need of whatever ran the C: its sample order and its real type."""

    law_after_observe: bool
    real: type[ctypes._SimpleCData]


def reference_scheme_of(design: Design) -> ReferenceScheme:
    return REFERENCE_SCHEMES[design.spec.codegen.scheme]


@dataclass(frozen=True)
class Check:
    """One row of the verify table; ``value`` None for a yes/no check, ``tolerance`` None
    with a value for information that is not checked."""

    design: str
    name: str
    value: float | None
    tolerance: float | None
    passed: bool
    note: str = ""

    @property
    def info(self) -> bool:
        return self.value is not None and self.tolerance is None


@dataclass
class VerificationReport:
    """All checks of one design plus timings (s) and the error bands (display unit of the output)."""

    name: str
    source: str
    checks: list[Check] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    bands: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)


def _row(name: str, label: str, value: float, tol: float | None, note: str = "") -> Check:
    return Check(name, label, float(value), tol, tol is None or bool(value <= tol), note)


def _within_spread(name: str, label: str, value: float, tol: float | None, note: str, spread: Callable[[], float]) -> Check:
    """A row held to ``tol``, or to SAFETY × the reference's own round-off spread when that
    is wider (``roundoff.py``); the spread is only computed when ``tol`` is exceeded."""
    if tol is None or value <= tol or not np.isfinite(value):
        return _row(name, label, value, tol, note)
    wider = SAFETY * spread()
    if wider <= tol:
        return _row(name, label, value, tol, note)
    return _row(name, label, value, wider, f"{note}; tol. {SAFETY:g}x the reference's round-off spread")


def _worst(values: np.ndarray, n: int) -> tuple[float, str]:
    labels = [f"x^_{i}" for i in range(n)] + [f"xi^_{j}" for j in range(len(values) - n)]
    i = int(np.argmax(values))
    return float(values[i]), f"worst {labels[i]}"


def _saturates(design: Design, u: np.ndarray) -> bool:
    limits = [v for v in (design.spec.controller.u_min, design.spec.controller.u_max) if v is not None]
    return any(np.any(u == float(v)) for v in limits)


def _replays(lib: CLibrary, ref: Trajectory) -> tuple[Replay, Replay]:
    return replay_sync(lib, ref.y, ref.r, ref.xhat, ref.u), replay(lib, ref.y, ref.r)


def replay_checks(
    design: Design, lib: IsolatedLibrary, ref: Trajectory, tol: Tolerances, report: VerificationReport, spread: Spread | None = None
) -> list[Check]:
    """One-sample and free-running replay of the reference's (y_k, r_k); the free run may
    widen to the reference's own ``spread`` (``roundoff.py``)."""
    sync, free = lib.call("replay", lambda c: _replays(c, ref))
    report.timings["C replay"] = sync.seconds + free.seconds
    return replay_rows(design, lib, sync, free, ref, tol, spread)


def replay_rows(
    design: Design, lib: Order, sync: Replay, free: Replay, ref: Trajectory, tol: Tolerances, spread: Spread | None = None, prefix: str = ""
) -> list[Check]:
    """The rows of the one-sample (``sync``) and free-running (``free``) replays, computed
    by the host's C or by a board (``pil_checks``, whose rows' names start with ``prefix``)."""
    name = design.name
    c_after, start, ref_after = sync_steps(lib, sync, ref)
    steps_ref = ref_after - start
    u_max = float(np.abs(ref.u).max())
    step_dev, step_note = _worst(max_rel(c_after - start, steps_ref, np.abs(steps_ref).max(axis=0)), ref.n)
    free_x, free_note = _worst(max_rel(free.xhat, ref.xhat, np.abs(ref.xhat).max(axis=0)), ref.n)
    free_tol, free_why = tol.free, f"rel. to max; {free_note}"
    if _saturates(design, ref.u):
        free_tol, free_why = None, f"not checked: u saturates; {free_note}"
    rows = [
        _row(name, f"{prefix}replay u, one sample", float(max_rel(sync.u, ref.u, u_max)), tol.replay, "rel. to max|u|"),
        _row(name, f"{prefix}replay x^ step, one sample", step_dev, tol.replay, f"rel. to max step; {step_note}"),
        _within_spread(
            name,
            f"{prefix}replay free-running u, x^",
            max(free_x, float(max_rel(free.u, ref.u, u_max))),
            free_tol,
            free_why,
            lambda: spread.free if spread else 0.0,
        ),
    ]
    if reference_scheme_of(design).backward_euler:
        rows.append(_residual_row(design, lib, sync, ref, prefix))
    return rows


def _residual_row(design: Design, lib: Order, sync: Replay, ref: Trajectory, prefix: str = "") -> Check:
    """Backward Euler's equations at every sample of the one-sample replay (implicit_checks)."""
    c_after, start, _ = sync_steps(lib, sync, ref)
    rows = slice(0, c_after.shape[0]) if lib.law_after_observe else slice(1, None)
    u_fed = np.concatenate([[0.0], ref.u[:-1]])[rows] if lib.law_after_observe else ref.u[:-1]
    real = np.float32 if lib.real is ctypes.c_float else np.float64
    y = ref.y[rows] if lib.law_after_observe else ref.y[:-1]
    ratio = residual_ratio(design, start, c_after, y, u_fed, real)
    return _row(design.name, f"{prefix}backward Euler residual, every sample", ratio, RESIDUAL_UNITS, "units of its round-off bound")


def _solve_row(design: Design, lib: IsolatedLibrary) -> Check:
    dev, where = lib.call("implicit solve", lambda c: solve_deviation(design, c))
    low, high = sweep_points(design).__abs__().min(), sweep_points(design).__abs__().max()
    tol = solve_tolerance(design)
    return _row(design.name, "implicit solve from x^ = 0, |z| sweep", dev, tol, f"rel. per component; |z| in [{low:.0e}, {high:.0e}]; worst at {where:.1e}")


def sync_steps(lib: Order, sync: Replay, ref: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C's state after sample k, the state it started from, the reference's after it),
    over the samples where the reference has the state after: predictor order, the law's
    x̂ of row k+1; current order, row k itself."""
    assert sync.before is not None
    if lib.law_after_observe:
        return sync.xhat, sync.before, ref.xhat
    return sync.xhat[:-1], sync.before[:-1], ref.xhat[1:]


def _run_matches(lib: CLibrary, ref: Trajectory, u_steps: list[float], stepped: ctypes.Structure) -> tuple[bool, str]:
    """``<prefix>_run`` over the samples ``u_steps`` came from: the same u bits and final state."""
    if not hasattr(lib.lib, f"{lib.prefix}_run"):
        return False, f"{lib.prefix}_run is missing from the C"
    count = len(u_steps)
    batch = lib.init(ref.y[0])
    u_run = lib.run(batch, list(ref.y[:count]), [list(row) for row in ref.r[:count]])
    return u_run == u_steps and bytes(batch) == bytes(stepped), f"the same u and state bits, first {count} samples"


def api_checks(name: str, lib: CLibrary, ref: Trajectory, samples: int = 200) -> list[Check]:
    """init, law + observe = step, run = K steps, and a non-finite y or r: hold x̂, return the last u, flag."""
    if not lib.layout_ok:
        return [Check(name, "C API (state layout)", None, None, False, f"sizeof({lib.prefix}_state) differs from the documented struct")]
    a, b = lib.init(ref.y[0]), lib.init(ref.y[0])
    init_ok = list(a.xhat) == [ref.y[0]] + [0.0] * (lib.nx - 1) and a.u == 0 and a.faults == 0 and a.fault == 0
    worst, u_steps = 0.0, []
    u_max = max(float(np.abs(ref.u).max()), np.finfo(float).tiny)
    for k in range(min(samples, ref.y.size)):
        r = list(ref.r[k])
        if lib.law_after_observe:  # current order: observe with the last u, then the law
            lib.observe(a, ref.y[k], a.u)
            u_law = a.u = lib.law(a, r)
        else:
            u_law = lib.law(a, r)
            lib.observe(a, ref.y[k], u_law)
        u_step = lib.step(b, ref.y[k], r)
        u_steps.append(u_step)
        worst = max(worst, abs(u_law - u_step) / u_max, *(abs(p - q) / max(abs(q), 1e-300) for p, q in zip(a.xhat, b.xhat)))
    run_ok, run_note = _run_matches(lib, ref, u_steps, b)
    held, last_u = list(b.xhat), b.u
    k = min(samples, ref.y.size - 1)
    ok = lib.step(b, float("nan"), list(ref.r[k])) == last_u and list(b.xhat) == held and b.fault == 1 and b.faults == 1
    ok = ok and lib.step(b, ref.y[k], [float("inf")] * (lib.n + 1)) == last_u and list(b.xhat) == held and b.faults == 2
    lib.step(b, ref.y[k], list(ref.r[k]))
    ok = ok and b.fault == 0 and b.faults == 2
    return [*_api_rows(name, lib, ok, init_ok, worst, samples, run_ok, run_note), _restart_check(name, lib, ref, k)]


def outlier_checks(name: str, lib: CLibrary, ref: Trajectory, limit: Fraction, max_rejects: int, samples: int = 200) -> list[Check]:
    """The planted outlier of one joint, as ``joints_outlier_checks`` plants it on J joints:
    after ``samples`` clean samples, a y beyond the limit from x̂_0 is the step with
    y := x̂_0 (the clean path at innovation 0, which the replays check against the
    reference), bit for bit, with fault = 3 and one rejection counted; the next clean
    sample is good. ``max_rejects`` outliers in a row, and the next restarts x̂ = (y, 0, …)
    with the last u held (fault = 2); the sample after it is good."""
    k = min(samples, ref.y.size - 2)
    clean = lib.init(ref.y[0])
    for j in range(k):
        lib.step(clean, ref.y[j], list(ref.r[j]))
    copy = lambda s: type(s).from_buffer_copy(s)  # noqa: E731
    r = list(ref.r[k])
    bad = float(clean.xhat[0]) + 4 * float(limit) + 1.0
    c, oracle = copy(clean), copy(clean)
    u = lib.step(c, bad, r)
    u_want = lib.step(oracle, float(oracle.xhat[0]), r)
    ok = u == u_want and list(c.xhat) == list(oracle.xhat) and c.fault == 3 and c.faults == clean.faults + 1 and c.rejects == 1
    lib.step(c, ref.y[k + 1], list(ref.r[k + 1]))
    ok = ok and c.fault == 0 and c.rejects == 0
    rows = [Check(name, "outlier: y := x^_0, fault 3", None, None, bool(ok), "the clean step at innovation 0, bit for bit; then good")]
    c = copy(clean)
    ok = True
    for _ in range(max_rejects):
        lib.step(c, bad, r)
        ok = ok and c.fault == 3
    last = c.u
    u = lib.step(c, bad, r)
    ok = ok and u == last and c.fault == 2 and list(c.xhat) == [lib.real(bad).value] + [0.0] * (lib.nx - 1) and c.rejects == 0
    lib.step(c, bad, r)
    ok = ok and c.fault == 0
    rows.append(Check(name, f"{max_rejects} outliers in a row: restart", None, None, bool(ok), "x^ = (y, 0, ...), last u held; then good"))
    return rows


def _restart_check(name: str, lib: CLibrary, ref: Trajectory, k: int) -> Check:
    """A NaN in x̂_0: the step keeps the last u, restarts x̂ = (y, 0, …), flags fault = 2;
    the next sample is good again (DESIGN.md §3). Exact: no reference needed."""
    k = min(k, ref.y.size - 2)
    c = lib.init(ref.y[0])
    for j in range(k):
        lib.step(c, ref.y[j], list(ref.r[j]))
    c.xhat[0], last_u, y = math.nan, c.u, lib.real(ref.y[k]).value
    ok = lib.step(c, ref.y[k], list(ref.r[k])) == last_u and c.fault == 2 and list(c.xhat) == [y] + [0.0] * (lib.nx - 1)
    ok = ok and math.isfinite(lib.step(c, ref.y[k + 1], list(ref.r[k + 1]))) and c.fault == 0
    return Check(name, "NaN in x^: restart from y, flag", None, None, bool(ok), "fault = 2, then good")


def innovation_check(design: Design, ref: Trajectory) -> Check | None:
    """The largest |y − x̂_0| of the clean reference run against ``observer.innovation_limit``:
    a limit that fires on clean signals rejects good samples (None without a limit).

    Verify compares the C with the reference only on such clean runs, so the reference
    need not model the limit: where it would act, this row fails first."""
    limit = design.spec.observer.innovation_limit
    if limit is None:
        return None
    before = ref.xhat[:, 0]  # predictor: the estimate before the step
    if reference_scheme_of(design).law_after_observe:  # current: the row before, x̂_0 = y_0 first
        before = np.concatenate([ref.y[:1], ref.xhat[:-1, 0]])
    worst = float(np.abs(ref.y - before).max())
    return _row(design.name, "innovation limit never fires on the clean run", worst, float(limit), "max |y - x^_0|, ideal sensor")


def _api_rows(name: str, lib: CLibrary, ok: bool, init_ok: bool, worst: float, samples: int, run_ok: bool, run_note: str) -> list[Check]:
    return [
        Check(name, "init: x^ = (y0, 0, ...), u = 0", None, None, bool(init_ok), "no faults"),
        _row(name, "law + observe = step", worst, DOUBLE.replay, f"first {samples} samples"),
        Check(name, "run = K steps", None, None, run_ok, run_note),
        Check(name, "non-finite y or r: hold, last u, flag", None, None, bool(ok), "fault = 1, faults counted"),
    ]


def verify_design(
    design: Design,
    c_dir: Path,
    source: str,
    exp: Experiment,
    substeps: int = SUBSTEPS,
    setup: Setup = (),
    time_limit: float | None = None,
    board: tuple[Board, BoardRows] | None = None,
) -> VerificationReport:
    """All checks of ``design`` against the C in ``c_dir`` on experiment ``exp``.

    ``setup``: run-time settings of a ``codegen.tunable`` C, made after every init; the
    reference is ``design``, which must then be the spec regenerated at those values.

    The comparisons use the ideal sensor: with an encoder a 1e-8 rad difference moves a
    reading by a whole count now and then, and the loops part ways. With any sensor but
    the ideal one, both bands are reported as information.

    The C runs in child processes (``c_child``), each check's run limited to
    ``time_limit`` seconds of CPU time (default ``c_child.default_time_limit`` of the
    experiment's samples; ``c_child.wall_backstop`` of it in wall-clock time); a crash, an
    early exit or a run out of time is a CheckFailed naming the check.

    ``board``: a Cortex-M target's board and the function of its rows
    (``pil_checks.board_checks``, passed in: that module builds on this one's rows); the C
    also runs on it, emulated, in the replays and the closed loop (processor-in-the-loop).
    """
    if exp.gain_factor != 1:
        raise SpecError("experiment", "verify compares the C of the spec itself; the gain factor must be 1", str(exp.gain_factor))
    spec, name = design.spec, design.name
    tol = FLOAT if spec.codegen.scalar == "float" else IMPLICIT_DOUBLE if reference_scheme_of(design).backward_euler else DOUBLE
    report = VerificationReport(name, source)
    ideal = ideal_sensor(spec)
    sym = exp.channel.symbol
    ref = run_experiment(dataclasses.replace(design, spec=ideal), exp, substeps)
    report.timings["reference"] = ref.seconds
    seconds = default_time_limit(ref.y.size) if time_limit is None else time_limit
    # A loop that does not track at all makes every later comparison meaningless.
    window = (ref.t >= exp.band_window[0]) & (ref.t <= exp.band_window[1])
    tracks = bool(np.isfinite(ref.x).all() and np.isfinite(ref.u).all()) and float(np.abs(ref.error[window]).max()) < exp.amplitude_model
    report.checks.append(Check(name, f"reference closed loop tracks {sym}_r", None, None, tracks, f"finite, |{sym} - {sym}_r| < A in the band window"))
    plant = rig_plant(ideal, substeps)
    start = time.perf_counter()
    with isolated_library(c_dir, name, plant.model, law_after_observe(design), seconds, setup) as lib:
        report.timings["C build"] = time.perf_counter() - start
        # NX too: a header whose NX disagrees with n + m sized the replay's buffers wrongly
        # and verify stopped on exit 3 (attack round 2)
        orders = (lib.n, lib.m, lib.nx) == (design.n, design.m, design.N)
        report.checks.append(Check(name, "C orders n, m match the design", None, None, orders, f"C has n = {lib.n}, m = {lib.m}, NX = {lib.nx}"))
        if orders:  # the buffers below are sized from the design; stop before misusing them
            _c_checks(design, c_dir, exp, substeps, lib, plant, ref, tol, report, board)
    return report


def _c_checks(
    design: Design,
    c_dir: Path,
    exp: Experiment,
    substeps: int,
    lib: IsolatedLibrary,
    plant: Plant,
    ref: Trajectory,
    tol: Tolerances,
    report: VerificationReport,
    board: tuple[Board, BoardRows] | None = None,
) -> None:
    """verify_design's checks of the C whose orders match the design (``plant``: the rig
    with the ideal sensor, the one ``lib`` was built for)."""
    spec, name, channel, sym = design.spec, design.name, exp.channel, exp.channel.symbol
    ideal = ideal_sensor(spec)
    signals = experiment_signals(spec, exp)
    ref_band = error_band(ref, exp.band_window, channel)
    spread = Spread(dataclasses.replace(design, spec=ideal), plant, signals, ref, exp.band_window, ref_band, channel.scale, spec.codegen.scalar)
    report.checks += replay_checks(design, lib, ref, tol, report, spread)
    if reference_scheme_of(design).backward_euler:
        report.checks.append(_solve_row(design, lib))
    run = lib.call("closed loop", lambda c: c_closed_loop(c, plant, signals))
    report.timings["C closed loop"] = run.seconds
    window_words = f"t in [{exp.band_window[0]:g}, {exp.band_window[1]:g}] s"
    report.bands["reference"], report.bands["C"] = ref_band, error_band(run, exp.band_window, channel)
    unit = f"{channel.model_unit}; " if channel.model_unit else ""
    report.checks += [
        _within_spread(
            name,
            f"closed loop max|{sym}_C - {sym}_ref|",
            float(max_rel(run.output, ref.output, 1.0)),
            tol.trajectory,
            f"{unit}ideal sensor",
            lambda: spread.closed_loop,
        ),
        _within_spread(
            name,
            "closed loop error band",
            band_deviation(report.bands["reference"], report.bands["C"]),
            tol.band,
            f"rel.; {window_words}",
            lambda: spread.error_band,
        ),
    ]
    if spec.rig is not None and spec.rig.sensor != IDEAL:
        sensed_ref = run_experiment(design, exp, substeps)
        sensed_plant = rig_plant(spec, substeps)
        ref_key, c_key = f"reference, {spec.rig.sensor.kind}", f"C, {spec.rig.sensor.kind}"
        report.bands[ref_key] = error_band(sensed_ref, exp.band_window, channel)
        with isolated_library(c_dir, name, sensed_plant.model, law_after_observe(design), lib.seconds, lib.setup) as sensed_lib:
            sensed = sensed_lib.call("closed loop with the sensor", lambda c: c_closed_loop(c, sensed_plant, signals))
        report.bands[c_key] = error_band(sensed, exp.band_window, channel)
        dev = band_deviation(report.bands[ref_key], report.bands[c_key])
        report.checks.append(_row(name, f"band with the {spec.rig.sensor.describe()}", dev, None, "not checked: the sensor; see the bands"))
    report.checks += lib.call("C API", lambda c: api_checks(name, c, ref))
    if board is not None:
        board[1](design, c_dir, board[0], exp, plant, signals, ref, run, tol, spread, report)
    gate = innovation_check(design, ref)
    if gate is not None:
        report.checks.append(gate)
        report.checks += lib.call("outliers", lambda c: outlier_checks(name, c, ref, design.spec.observer.innovation_limit, design.spec.observer.max_rejects))


# ---- J > 1 joints (DESIGN.md §9): the same rows, from the multi-joint C and the reference of eq. 20 ----

#: the one-sample replay of the multi-joint C (relative to each signal's range): measured
#: ≤ 5e-16 (tests/test_joints_c.py); a 1e-6 fault in one M0 entry shows as ≥ 1e-9
JOINTS_REPLAY_TOL = 1e-12
#: a float build's planted outlier against the (double) reference, one sample: float's
#: rounding of one step, relative to each signal's range
FLOAT_OUTLIER_TOL = 1e-5


def _arm_files(c: JointsCompiled, design: JointsDesign) -> tuple[JointsLibrary, JointsCLoop]:
    return JointsLibrary(c.library, design, strict=False, setup=c.setup), JointsCLoop.load(c.loop, design, c.plant)


@dataclass(frozen=True)
class JointsCompiled:
    """The shared objects of one multi-joint C: the controller alone and in the loop with ``plant``."""

    library: Path
    loop: Path
    plant: Plant
    seconds: float  # time limit of one child
    setup: tuple[tuple[str, float], ...] = ()  # codegen.tunable setters made after every init (rftc verify --set)

    def call(self, design: JointsDesign, check: str, fn: Callable[[JointsLibrary, JointsCLoop], T]) -> T:
        """``fn(library, loop)`` in a child that loads both (``c_child``); ``check`` names it in an error."""
        return run_in_child(f"{design.name}: check '{check}'", self.seconds, lambda: fn(*_arm_files(self, design)))


def verify_joints_design(
    design: JointsDesign,
    files: dict[str, str],
    r: np.ndarray,
    loads: np.ndarray | None,
    plant: Plant,
    time_limit: float | None = None,
    setup: tuple[tuple[str, float], ...] = (),
    board: Board | None = None,
) -> VerificationReport:
    """Every check of ``verify_design`` that has a meaning for J joints, on the C in ``files``
    against the reference of eq. 20 (``reference.ChannelsReference``), on ``plant`` (the rig's arm with
    an ideal sensor) over the references ``r`` (K×J×(n+1)) and ``loads``. Each check that
    calls the C runs in its own child (``c_child``). ``setup``: the setter calls
    (``designer.joints_at``) made after every init of a ``codegen.tunable`` C, ``design``
    then being the design at those values (``rftc verify --set``). ``board``: the same C
    on that Cortex-M board too (QEMU, ``pil_joints``): its one-sample and free-running
    replays against the reference, and its instructions per step."""
    name, ts = design.name, float(design.spec.ts)
    report = VerificationReport(name, "generated")
    samples = r.shape[0]
    seconds = default_time_limit(samples) if time_limit is None else time_limit
    ref = ChannelsReference(design)
    start = time.perf_counter()
    ref_run = reference_arm_loop(reference_stepper(ref, np.zeros(design.J)), plant, r, ts, loads)
    report.timings["reference"] = time.perf_counter() - start
    amplitude = float(np.max(np.abs(r[:, :, 0])))
    half = slice(samples // 2, None)
    finite = bool(np.isfinite(ref_run.x).all() and np.isfinite(ref_run.tau).all())
    tracks = finite and float(np.abs(ref_run.error[half]).max()) < amplitude
    report.checks.append(Check(name, "reference closed loop tracks q_r", None, None, tracks, "finite, |q - q_r| < max A in the second half"))
    with tempfile.TemporaryDirectory(prefix="rftc-jc-") as tmp:
        start = time.perf_counter()
        compiled = JointsCompiled(
            compile_joints_library(files, design, Path(tmp) / "lib"), compile_loop(files, design, plant, Path(tmp) / "loop", setup), plant, seconds, setup
        )
        report.timings["C build"] = time.perf_counter() - start
        layout, orders = compiled.call(design, "load", lambda lib, loop: (lib.layout_ok, lib.c_orders))
        want = (design.J, design.n, sum(d.N for d in design.joints))
        report.checks.append(Check(name, "C orders J, n, NX match the design", None, None, orders == want, f"C has J, n, NX = {', '.join(map(str, orders))}"))
        if orders != want:
            return report
        if not layout:
            report.checks.append(Check(name, "C API (state layout)", None, None, False, f"sizeof({name}_state) differs from the documented struct"))
            return report
        run = compiled.call(design, "closed loop", lambda lib, loop: loop.run(r, ts, loads))
        report.timings["C closed loop"] = run.seconds
        # the C's run in a child; the reference's sample-synchronous and free runs here
        dtype = np.float32 if _real_of(design) == "float" else np.float64
        y_c, r_c = run.y.astype(dtype).astype(float), r.astype(dtype).astype(float)
        c = compiled.call(design, "replay", lambda lib, loop: c_run(lib, y_c, r_c))
        rep = joints_compare(ref, c, run.y, r, dtype)
        ref_free = _reference_free_run(ref, y_c, r_c)
        report.checks += joints_innovation_rows(design, y_c, ref_free[1], y_c[0])
        free_dev = max(
            float(max_rel(c.tau, ref_free[0], np.abs(ref_free[0]).max(axis=0)).max()),
            float(max_rel(c.xhat, ref_free[1], np.abs(ref_free[1]).max(axis=0)).max()),
        )
        bands = [(float(e.min()), float(e.max())) for e in (run.error[half].T)]
        ref_bands = [(float(e.min()), float(e.max())) for e in (ref_run.error[half].T)]
        for j in range(design.J):
            report.bands[f"reference, q_{j}"], report.bands[f"C, q_{j}"] = ref_bands[j], bands[j]
        report.checks += [
            _row(name, "replay tau, one sample", rep.tau, JOINTS_REPLAY_TOL, "rel. to max|tau_j|"),
            _row(name, "replay x^, one sample", rep.xhat, JOINTS_REPLAY_TOL, "rel. to max per component"),
            _within_spread(
                name,
                "replay free-running tau, x^",
                free_dev,
                DOUBLE.free if _real_of(design) == "double" else None,
                "rel. to max",
                lambda: _joints_free_spread(ref, y_c, r_c, ref_free),
            ),
            _row(name, "closed loop max|q_C - q_ref|", float(np.abs(run.q - ref_run.q).max()), CLOSED_LOOP_TOL * amplitude, "rad; ideal sensor"),
            _row(name, "closed loop error band", max(band_deviation(a, b) for a, b in zip(ref_bands, bands)), DOUBLE.band, "rel.; worst joint; second half"),
        ]
        if design.spec.rig is not None and design.spec.rig.sensor != IDEAL:
            report.checks.append(_sensed_row(design, files, r, loads, ref_bands, compiled))
        report.checks += compiled.call(design, "C API", lambda lib, loop: joints_api_checks(design, lib, ref, run.y, r))
        if board is not None:
            report.checks += _joints_board_rows(design, files, board, ref, c, y_c, r_c, ref_free, seconds, report)
        tol = JOINTS_REPLAY_TOL if _real_of(design) == "double" else FLOAT_OUTLIER_TOL
        if any(d.spec.observer.innovation_limit is not None for d in design.joints):
            report.checks += compiled.call(design, "outliers", lambda lib, loop: joints_outlier_checks(design, lib, ref, run.y, r, min(200, samples - 3), tol))
    return report


def _real_of(design: JointsDesign) -> str:
    return design.joints[0].spec.codegen.scalar


def _sensed_row(design: JointsDesign, files: dict[str, str], r: np.ndarray, loads: np.ndarray | None, ref_bands: list, compiled: JointsCompiled) -> Check:
    """The C with the rig's sensor against the ideal reference: information, as for one joint."""
    from rftc.verification.plants.arm import arm_plant

    sensed = arm_plant(design.spec.rig, float(design.spec.ts), SUBSTEPS)
    noise = noise_sequence(design.spec.rig.sensor, r.shape[0], design.J)
    with tempfile.TemporaryDirectory(prefix="rftc-jcs-") as tmp:
        loop_path = compile_loop(files, design, sensed, Path(tmp), compiled.setup)
        run = run_in_child(
            f"{design.name}: check 'closed loop with the sensor'",
            compiled.seconds,
            lambda: JointsCLoop.load(loop_path, design, sensed).run(r, float(design.spec.ts), loads, noise),
        )
    half = slice(r.shape[0] // 2, None)
    dev = max(band_deviation(b, (float(e.min()), float(e.max()))) for b, e in zip(ref_bands, run.error[half].T))
    return _row(design.name, f"band with the {design.spec.rig.sensor.describe()}", dev, None, "not checked: the sensor; see the bands")


def _joints_board_rows(
    design: JointsDesign,
    files: dict[str, str],
    board: Board,
    ref: ChannelsReference,
    host: CRun,
    y: np.ndarray,
    r: np.ndarray,
    ref_free: tuple[np.ndarray, np.ndarray],
    seconds: float,
    report: VerificationReport,
) -> list[Check]:
    """The multi-joint C on ``board`` (``pil_joints``), each run in a child: the one-sample
    replay from the host C's states and the free-running replay, against the reference."""
    name, prefix = design.name, f"{board.target}: "
    with tempfile.TemporaryDirectory(prefix="rftc-jpil-") as tmp:
        c_dir = Path(tmp) / "c"
        c_dir.mkdir()
        for fname in (f"{name}.h", f"{name}.c"):
            (c_dir / fname).write_text(files[fname])
        start = time.perf_counter()
        firmware = run_in_child(f"{name}: {prefix}cross build", seconds, lambda: build_joints_firmware(design, board, Path(tmp) / "fw", c_dir))
        report.timings[f"{board.target} build"] = time.perf_counter() - start
        sync = run_in_child(f"{name}: check '{prefix}replay'", seconds, lambda: board_joints_replay(firmware, y, r, (host.xhat_before, host.u_before)))
        free = run_in_child(f"{name}: check '{prefix}replay'", seconds, lambda: board_joints_replay(firmware, y, r))
    report.timings[f"{board.target} replay"] = free.seconds
    rep = joints_compare(ref, CRun(host.xhat_before, host.u_before, sync.tau, sync.xhat), y, r)
    free_dev = max(
        float(max_rel(free.tau, ref_free[0], np.abs(ref_free[0]).max(axis=0)).max()),
        float(max_rel(free.xhat, ref_free[1], np.abs(ref_free[1]).max(axis=0)).max()),
    )
    ins = free.instructions
    return [
        _row(name, f"{prefix}replay tau, one sample", rep.tau, JOINTS_REPLAY_TOL, "rel. to max|tau_j|; from the host C's states"),
        _row(name, f"{prefix}replay x^, one sample", rep.xhat, JOINTS_REPLAY_TOL, "rel. to max per component"),
        _within_spread(
            name,
            f"{prefix}replay free-running tau, x^",
            free_dev,
            DOUBLE.free if _real_of(design) == "double" else None,
            "rel. to max",
            lambda: _joints_free_spread(ref, y, r, ref_free),
        ),
        _row(name, f"{prefix}instructions per step", float(ins.mean()), None, f"mean {ins.mean():.0f}, max {ins.max():.0f} (+-40) over {ins.size} steps"),
    ]


def _joints_free_spread(ref: ChannelsReference, y: np.ndarray, r: np.ndarray, base: tuple[np.ndarray, np.ndarray]) -> float:
    """The reference's own round-off spread of a free run (the single joint's ``Spread``
    for J joints): its free runs on y moved by one unit in the last place either way,
    the largest pairwise deviation in the measure of the free-running row. A design whose
    observer amplifies the last bit of y this much cannot be held to a fixed bound."""
    runs = [base] + [_reference_free_run(ref, y * (1 + sign * np.finfo(float).eps), r) for sign in (1, -1)]
    worst = 0.0
    for i, a in enumerate(runs):
        for b in runs[i + 1 :]:
            worst = max(worst, float(max_rel(a[0], b[0], np.abs(b[0]).max(axis=0)).max()), float(max_rel(a[1], b[1], np.abs(b[1]).max(axis=0)).max()))
    return worst


def _reference_free_run(ref: ChannelsReference, y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = ref.initial(y[0])
    taus, xs = np.zeros((y.shape[0], len(ref.joints))), np.zeros((y.shape[0], sum(j.big_n for j in ref.joints)))
    for k in range(y.shape[0]):
        taus[k] = ref.step(s, y[k], r[k])
        xs[k] = s.flat()
    return taus, xs


def _restart_ok(lib: JointsLibrary, s: ctypes.Structure, y: np.ndarray) -> bool:
    """x̂ = (y_j, 0, …, 0) in every joint's block."""
    want = np.zeros(lib.nx)
    at = 0
    for j, d in enumerate(lib.design.joints):
        want[at] = lib.dtype(y[j])
        at += d.N
    return bool(np.array_equal(lib.xhat(s), want))


def joints_api_checks(design: JointsDesign, lib: JointsLibrary, ref: ChannelsReference, y: np.ndarray, r: np.ndarray, samples: int = 200) -> list[Check]:
    """init, M0(q), law + observe = step, run = K steps, and the fault paths (hold on a
    non-finite y or r; restart from y on a NaN or an overflowing estimate, flagged on that
    sample, then good), as ``api_checks`` for one joint."""
    name = design.name
    k_max = min(samples, y.shape[0] - 3)
    a, b = lib.init(y[0]), lib.init(y[0])
    init_ok = _restart_ok(lib, a, y[0]) and not any(a.u[:]) and a.faults == 0 and a.fault == 0
    worst, taus = 0.0, []
    tau_max = max(float(np.abs(r[:, :, 0]).max()), np.finfo(float).tiny)
    for k in range(k_max):
        if ref.law_after_observe:  # current order: observe with the torques applied since the last sample, then the law
            lib.observe(a, y[k], np.array(a.u[:]))
            t_law = lib.law(a, y[k], r[k])
            a.u[:] = [float(v) for v in t_law]  # what the step stores; law and observe change no u
        else:
            t_law = lib.law(a, y[k], r[k])
            lib.observe(a, y[k], t_law)
        t_step = lib.step(b, y[k], r[k])
        taus.append(t_step)
        worst = max(
            worst, float(np.abs(t_law - t_step).max()) / tau_max, float(max_rel(lib.xhat(a), lib.xhat(b), np.maximum(np.abs(lib.xhat(b)), 1e-300)).max())
        )
    tau_max = max(float(np.abs(taus).max()), np.finfo(float).tiny)
    batch = lib.init(y[0])
    run_ok = bool(np.array_equal(lib.run(batch, y[:k_max], r[:k_max]), np.array(taus)) and bytes(batch) == bytes(b))
    qs = [y[k] for k in range(0, y.shape[0], max(1, y.shape[0] // 16))]
    m_dev = max(float(np.abs(lib.inertia(q) - ref.m0(q.astype(lib.dtype).astype(float))).max() / np.abs(ref.m0(q)).max()) for q in qs)
    # non-finite y, then r: hold x̂, the last τ, fault 1, counted; then good
    held, last = lib.xhat(b), np.array(b.u[:])
    bad_y = np.array(y[k_max], dtype=float)
    bad_y[-1] = math.nan
    bad_r = np.array(r[k_max], dtype=float)
    bad_r[0, -1] = math.inf
    hold_ok = np.array_equal(lib.step(b, bad_y, r[k_max]), last) and np.array_equal(lib.xhat(b), held) and b.fault == 1 and b.faults == 1
    hold_ok = hold_ok and np.array_equal(lib.step(b, y[k_max], bad_r), last) and np.array_equal(lib.xhat(b), held) and b.fault == 1 and b.faults == 2
    lib.step(b, y[k_max], r[k_max])
    hold_ok = bool(hold_ok and b.fault == 0 and b.faults == 2)
    rows = [
        Check(name, "init: x^ = (y0_j, 0, ...), tau = 0", None, None, init_ok, "every joint's block; no faults"),
        _row(name, "M0(q) = the reference's", m_dev, JOINTS_REPLAY_TOL, f"rel. to max|M0|; {len(qs)} recorded q"),
        _row(name, "law + observe = step", worst, DOUBLE.replay, f"first {k_max} samples"),
        Check(name, "run = K steps", None, None, run_ok, f"the same tau and state bits, first {k_max} samples"),
        Check(name, "non-finite y or r: hold, last tau, flag", None, None, hold_ok, "fault = 1, faults counted"),
    ]
    # a NaN the law reads (x̂_0: the law's path), and the last two estimates of joint 0 at
    # DBL_MAX (the observer's step overflows; the law reads them too when m < 3)
    end = design.joints[0].N
    for label, planted in (
        ("NaN in x^: restart from y, flag", {0: math.nan}),
        ("x^ overflowing in the step: restart, flag", dict.fromkeys((end - 2, end - 1), sys.float_info.max)),
    ):
        c = lib.init(y[0])
        for k in range(k_max):
            lib.step(c, y[k], r[k])
        last = np.array(c.u[:])
        for i, value in planted.items():
            c.xhat[i] = value
        ok = np.array_equal(lib.step(c, y[k_max], r[k_max]), last) and c.fault == 2 and _restart_ok(lib, c, y[k_max])
        tau = lib.step(c, y[k_max + 1], r[k_max + 1])
        ok = bool(ok and np.all(np.isfinite(tau)) and c.fault == 0)
        rows.append(Check(name, label, None, None, ok, "on that sample fault = 2, then good"))
    return rows


# ---- observer.innovation_limit for J joints (outlier rejection, fault 3) -----------------
#
# As for one joint (innovation_check), the reference has no model of the limit: verify
# compares C and reference on clean runs, and a row fails a limit the clean run reaches.
# The fault path is planted on the C and its result checked against the documented one,
# computed by the reference: an outlier y_j (|y_j - x^_j0| beyond joint j's limit, x^ held
# before the step) is replaced by x^_j0 for joint j's observer and for M0(q), the laws run
# as usual, fault = 3; after observer.max_rejects rejections of joint j in a row, the next
# restarts every estimate from y (fault = 2).


def _offsets(design: JointsDesign) -> list[int]:
    out, at = [], 0
    for d in design.joints:
        out.append(at)
        at += d.N
    return out


def joints_innovation_rows(design: JointsDesign, y: np.ndarray, xhat_after: np.ndarray, y0: np.ndarray) -> list[Check]:
    """Per joint with a limit: the largest |y_j − x̂_j0| of a clean reference run (``y``
    K×J its readings, ``xhat_after`` K×NX the estimate after each sample, from init at
    ``y0``) against the limit, x̂ as held before each step."""
    rows = []
    for j, (d, at) in enumerate(zip(design.joints, _offsets(design))):
        limit = d.spec.observer.innovation_limit
        if limit is None:
            continue
        before = np.concatenate([[y0[j]], xhat_after[:-1, at]])
        worst = float(np.abs(y[:, j] - before).max())
        rows.append(
            Check(
                design.name,
                f"innovation limit of joint {j} never fires on the clean run",
                worst,
                float(limit),
                worst <= float(limit),
                "max |y_j - x^_j0|, ideal sensor",
            )
        )
    return rows


def _copy(s: ctypes.Structure) -> ctypes.Structure:
    return type(s).from_buffer_copy(s)


def joints_outlier_checks(
    design: JointsDesign, lib: JointsLibrary, ref: ChannelsReference, y: np.ndarray, r: np.ndarray, k_max: int, tol: float
) -> list[Check]:
    """The planted outlier on each joint with a limit, after ``k_max`` clean samples of the
    recorded ``y`` (K×J), ``r`` (K×J×(n+1)): fault 3 with the reference's τ and x̂ for the
    substituted y (within ``tol`` relative to the clean run's range), rejects counted, a
    clean sample then good; ``max_rejects`` outliers in a row, then the restart (fault 2)."""
    name, rows = design.name, []
    clean = lib.init(y[0])
    taus, xs = [], []
    for k in range(k_max):
        taus.append(lib.step(clean, y[k], r[k]))
        xs.append(lib.xhat(clean))
    tau_scale = np.maximum(np.abs(np.array(taus)).max(axis=0), 1e-300)
    x_scale = np.maximum(np.abs(np.array(xs)).max(axis=0), 1e-300)
    as_c = lambda v: np.asarray(v, dtype=lib.dtype).astype(float)  # noqa: E731 - the inputs as the C reads them
    for j, (d, at) in enumerate(zip(design.joints, _offsets(design))):
        limit = d.spec.observer.innovation_limit
        if limit is None:
            continue
        bad = as_c(y[k_max]).copy()
        bad[j] = float(as_c(bad[j] + 4 * float(limit) + 1.0))  # beyond the limit whatever x^_j0 is near y_j
        # one outlier: the reference's step with y_j replaced by x^_j0, from the C's state
        c = _copy(clean)
        held, last = lib.xhat(c), np.array(c.u[:], dtype=float)
        seen = bad.copy()
        seen[j] = held[at]
        want = ref.state_from(held, last)
        tau_want = ref.step(want, seen, as_c(r[k_max]))
        tau = lib.step(c, bad, r[k_max])
        dev = max(float((np.abs(tau - tau_want) / tau_scale).max()), float((np.abs(lib.xhat(c) - want.flat()) / x_scale).max()))
        ok = c.fault == 3 and c.faults == 1 and c.rejects[j] == 1 and dev <= tol and np.array_equal(np.array(c.u[:]), tau)
        lib.step(c, y[k_max + 1], r[k_max + 1])
        ok = bool(ok and c.fault == 0 and c.rejects[j] == 0 and c.faults == 1)
        rows.append(Check(name, f"outlier on joint {j}: y_{j} := x^_0, fault 3", dev, tol, ok, "the reference's tau, x^; rejects counted, then good"))
        # max_rejects outliers in a row are rejected, the next restarts from y
        c = _copy(clean)
        ok = True
        for _ in range(d.spec.observer.max_rejects):
            lib.step(c, bad, r[k_max])
            ok = ok and c.fault == 3
        last = np.array(c.u[:])
        tau = lib.step(c, bad, r[k_max])
        want_x = np.zeros(lib.nx)
        for i, a in enumerate(_offsets(design)):
            want_x[a] = float(as_c(bad[i]))
        ok = ok and np.array_equal(tau, last) and c.fault == 2 and np.array_equal(lib.xhat(c), want_x) and c.rejects[j] == 0
        lib.step(c, bad, r[k_max])
        ok = bool(ok and c.fault == 0 and c.rejects[j] == 0)
        rows.append(
            Check(name, f"{d.spec.observer.max_rejects} outliers in a row on joint {j}: restart", None, None, ok, "then y_j is taken: fault 2, then good")
        )
    return rows
