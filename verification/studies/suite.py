"""The paper's experiments on the spec's rig, for a design and its linear baseline.

Experiment 1 (offload, ideal sensor and 2^16-count encoder), experiment 2 (onload, when
the rig has a load), experiment 3 (gain factor f ∈ the paper's F_VALUES), and a bisection
for the interval of f around 1 that keeps each loop stable, beside the interval the
linear model predicts for the baseline. Everything is measured on the CasADi reference
closed loop; units and words come from the rig's plant kind.

Every comparison, each bisection and the linear prediction is independent of the others:
they run as tasks of one ``pool.Pool`` (both cores by default), longest first, and are
put back in report order, so the suite is the same whatever the number of workers.

A multi-joint design's suite (:func:`run_study`) is C in the loop on the rig's true arm
(the arm's reference loop is the Python one of ``joints_loop``, too slow for 6 s runs):
experiments 1 and 2 and the gain factors for the design, the same laws with M0
decentralised (the nominal M(0)'s diagonal), the linear baseline with the design's M0 and
the linear baseline decentralised.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import partial

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.joints import JointsDesign
from rftc.designer.rigs.sensors import EncoderSensor
from rftc.designer.spec.model import Spec
from rftc.verification.experiments import (
    GAIN_FACTORS,
    SUBSTEPS,
    Experiment,
    check_run,
    decentralised,
    detuned,
    experiment_signals,
    experiment_window,
    gain_error_range,
    has_load,
    paper_experiment,
    reference_key,
    rig_loads,
    rig_plant,
    rig_references,
    run_experiment,
    run_samples,
    scaled,
    with_sensor,
)
from rftc.verification.harness.joints_cloop import ArmRun, JointsCLoop
from rftc.verification.paper_facts import F_VALUES
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.kinds import plant_kind
from rftc.verification.plants.model import PlantKind
from rftc.verification.plants.sensors import noise_sequence
from rftc.verification.pool import Pool, call, shared
from rftc.verification.reference.compiled import LoopKey
from rftc.verification.reference.loop import Trajectory
from rftc.verification.studies.disturbance import lumped_disturbance
from rftc.verification.studies.metrics import RunMetrics, run_metrics, shows_instability
from rftc.verification.studies.stability_interval import Interval, interval_around_one

ENCODER_BITS = 16  # the report's encoder run (not the paper's: it names no resolution)
Progress = Callable[[str], None]


@dataclass(frozen=True)
class Run:
    traj: Trajectory
    xi: np.ndarray
    metrics: RunMetrics


@dataclass(frozen=True)
class Comparison:
    """One experiment, run for the design and for its baseline."""

    key: str
    title: str
    experiment: Experiment
    design: Run
    baseline: Run

    @property
    def band_ratio(self) -> float | None:
        """Baseline band width over the design's: > 1 means the design's band is narrower."""
        d, b = self.design.metrics, self.baseline.metrics
        if not (d.stable and b.stable) or d.band_width == 0:
            return None
        return b.band_width / d.band_width


@dataclass(frozen=True)
class Sweep:
    comparisons: tuple[Comparison, ...]
    design_interval: Interval
    baseline_interval: Interval
    linear_interval: Interval | None  # python-control's prediction for the baseline
    linear_margins: tuple[tuple[float | None, float | None], float | None] | None  # gain interval, phase margin at f = 1


@dataclass(frozen=True)
class Suite:
    design: Design
    baseline: Design
    kind: PlantKind  # the rig's: channels, units and words of the report
    comparisons: tuple[Comparison, ...]
    sweep: Sweep
    seconds: float


def comparison_keys(spec: Spec) -> tuple[str, ...]:
    """Keys of the comparisons run_suite makes besides the f-sweep, in report order."""
    assert spec.rig is not None
    return ("offload", f"offload_encoder{ENCODER_BITS}", *(("onload",) if spec.rig.load is not None else ()))


def describe(exp: Experiment) -> str:
    """The reference and horizon of an experiment, in words, from its own values."""
    return f"{float(exp.amplitude):g}{exp.channel.inline}, {float(exp.frequency):g} Hz, {float(exp.duration):g} s"


def _run(design: Design, exp: Experiment) -> Run:
    traj = run_experiment(design, exp)
    signals = experiment_signals(design.spec, exp)
    xi = lumped_disturbance(rig_plant(design.spec), signals, traj, detuned(design, exp.gain_factor).spec.psi0)
    return Run(traj, xi, run_metrics(traj, exp.band_window, exp.amplitude_model, exp.channel, xi))


def _compare(key: str, title: str, design: Design, baseline: Design, exp: Experiment) -> Comparison:
    return Comparison(key, title, exp, _run(design, exp), _run(baseline, exp))


def with_encoder(design: Design, bits: int) -> Design:
    return derive(with_sensor(design.spec, EncoderSensor(bits)))


def stable_interval(design: Design) -> Interval:
    """f-interval around 1 in which experiment 3 stays stable, by bisection."""

    def stable(f: float) -> bool:
        exp = paper_experiment(design.spec, 3, Fraction(f).limit_denominator(10**9))
        criteria = (exp.band_window, exp.amplitude_model, exp.channel)
        # An unstable run usually shows it at the window's start: the rest is not simulated.
        traj = run_experiment(design, exp, stop=lambda block: shows_instability(block, *criteria))
        return run_metrics(traj, *criteria).stable

    return interval_around_one(stable, f_min=1e-2, f_max=1e2, grid=10, rel_tol=5e-3)


Margins = tuple[tuple[float | None, float | None], float | None]  # gain interval, phase margin


def linear_prediction(baseline: Design) -> tuple[Interval, Margins]:
    """python-control's interval for the baseline and its margins at f = 1.

    Imports python-control (and scipy.signal) here, not with the suite: only this task
    needs them, and in a pool it loads in a worker beside the other runs.
    """
    from rftc.verification.studies.linear_check import margins, predicted_interval

    m = margins(baseline, 1.0)
    return predicted_interval(baseline), (m.gain_interval, m.phase_margin_deg)


@dataclass(frozen=True)
class SuiteTasks:
    """The suite's independent tasks (``functools.partial``; each returns its part)."""

    comparisons: tuple[Callable[[], Comparison], ...]  # experiments 1, 1 with the encoder, 2 (when the rig has a load)
    sweep: tuple[Callable[[], Comparison], ...]  # experiment 3, one per f in F_VALUES
    intervals: tuple[Callable[[], Interval], Callable[[], Interval]]  # bisections: design, baseline
    linear: Callable[[], tuple[Interval, Margins]]

    def longest_first(self) -> list[Callable[[], object]]:
        """Every task, the long ones first (each bisection is ~19 runs; the linear prediction
        imports python-control), so that two workers finish together."""
        return [*self.intervals, self.linear, *self.comparisons, *self.sweep]


def suite_tasks(design: Design) -> SuiteTasks:
    """The tasks of ``run_suite`` for ``design`` and ``design.baseline()``."""
    baseline = design.baseline()
    spec = design.spec
    kind = plant_kind(spec)
    keys = comparison_keys(spec)
    exp1, exp2 = paper_experiment(spec, 1), paper_experiment(spec, 2)
    comparisons = [
        partial(_compare, keys[0], f"Experiment 1: offload ({describe(exp1)}), ideal sensor", design, baseline, exp1),
        partial(
            _compare,
            keys[1],
            f"Experiment 1: offload ({describe(exp1)}), encoder of 2^{ENCODER_BITS} {kind.encoder_counts}",
            with_encoder(design, ENCODER_BITS),
            with_encoder(baseline, ENCODER_BITS),
            exp1,
        ),
    ]
    rig_load = spec.rig.load if spec.rig is not None else None
    if rig_load is not None:
        load = f"{kind.load_words[0]} of {float(rig_load.value):.4g}{kind.load_words[1]} on [{float(rig_load.start):g}, {float(rig_load.stop):g}) s"
        comparisons.append(partial(_compare, keys[2], f"Experiment 2: onload ({describe(exp2)}, {load})", design, baseline, exp2))
    sweep = [partial(_compare, f"gain_f{float(f):g}", f"Experiment 3: f = {float(f):g}", design, baseline, paper_experiment(spec, 3, f)) for f in F_VALUES]
    intervals = (partial(stable_interval, design), partial(stable_interval, baseline))
    return SuiteTasks(tuple(comparisons), tuple(sweep), intervals, partial(linear_prediction, baseline))


def reference_keys(design: Design) -> set[LoopKey]:
    """The reference loops worth compiling for the suite (``reference_c``): the rig with its
    ideal sensor, for the design and its baseline, which every run but two uses (the gain
    factor and the load are parameters and signals of the same loops). The encoder's run is
    one run per design, cheaper on CasADi's VM than compiled."""
    exp1 = paper_experiment(design.spec, 1)
    return {reference_key(d, exp1) for d in (design, design.baseline())}


def run_suite(design: Design, progress: Progress = lambda _msg: None, pool: Pool | None = None) -> Suite:
    """Every experiment of the report, for ``design`` and ``design.baseline()``, on ``pool``
    (a fresh one of the default size when None)."""
    start = time.perf_counter()
    tasks = suite_tasks(design)
    order = tasks.longest_first()
    with shared(pool) as p:
        progress(
            f"experiments 1, 1 with a 2^{ENCODER_BITS}-count encoder{', 2' if len(tasks.comparisons) > 2 else ''}, 3 (gain factor f), "
            f"the bisections of the stable f-interval and the linear prediction: {len(order)} tasks on {p.workers} worker(s)"
        )
        results = p.map(call, order)
    return assemble_suite(design, tasks, results, time.perf_counter() - start)


def assemble_suite(design: Design, tasks: SuiteTasks, results: list[object], seconds: float) -> Suite:
    """The Suite from the results of ``tasks.longest_first()``, in that order."""
    design_interval, baseline_interval, (linear, margins), *runs = results  # type: ignore[misc]
    comparisons, sweep_runs = runs[: len(tasks.comparisons)], runs[len(tasks.comparisons) :]
    sweep = Sweep(tuple(sweep_runs), design_interval, baseline_interval, linear, margins)  # type: ignore[arg-type]
    return Suite(design, design.baseline(), plant_kind(design.spec), tuple(comparisons), sweep, seconds)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Study:
    """Every run of the build: {variant: {experiment: ArmRun}}, the gain sweep (the C's
    verification is ``pipeline.verify_joints``: every check of ``checks.verify_joints_design``)."""

    runs: dict[str, dict[str, ArmRun]]
    gain: dict[float, ArmRun]
    window: tuple[float, float]
    c_files: dict[str, dict[str, str]]
    gain_errors: dict[str, tuple[float, float]]  # variant -> eigenvalue range of M_true⁻¹·M0


#: the variants whose C a build verifies and writes
_VERIFIED = ("design", "linear")


def study_runs(design: JointsDesign) -> int:
    """How many closed-loop runs :func:`run_study` makes (its progress bar's total)."""
    return 4 * (1 + has_load(design)) + len(GAIN_FACTORS)


def run_study(design: JointsDesign, given: Mapping[str, Mapping[str, str]] | None = None, tick: Callable[[], None] = lambda: None) -> Study:
    """Every run of the multi-joint report; the C of the design and of its baseline (the
    variants written) taken from ``given`` (by design name) when there, else generated.
    ``tick`` is called after each run."""
    check_run(design)
    rig, ts = design.spec.rig, float(design.spec.ts)
    samples = run_samples(design)
    window = experiment_window(design)
    r = rig_references(design, samples)
    loads = rig_loads(design, samples)
    plant = arm_plant(rig, ts, SUBSTEPS)
    noise = noise_sequence(rig.sensor, samples, design.J)
    variants = {"design": design, "decentralised": decentralised(design), "linear": design.baseline(), "linear_decentralised": decentralised(design.baseline())}
    runs: dict[str, dict[str, ArmRun]] = {}
    c_files: dict[str, dict[str, str]] = {}
    for label, d in variants.items():
        # the decentralised twins share their designs' names, not their C
        files = dict(given[d.name]) if given is not None and label in _VERIFIED and d.name in given else dict(generate_files(d))
        loop = JointsCLoop(files, d, plant)
        runs[label] = {"offload": loop.run(r, ts, None, noise)}
        tick()
        if has_load(design):
            runs[label]["onload"] = loop.run(r, ts, loads, noise)
            tick()
        if label in _VERIFIED:
            c_files[d.name] = files
    gain = {}
    for f in GAIN_FACTORS:
        d = scaled(design, Fraction(f).limit_denominator(100))
        gain[f] = JointsCLoop(dict(generate_files(d)), d, plant).run(r, ts, None, noise)
        tick()
    errors = {k: gain_error_range(design, variants[k]) for k in ("design", "decentralised")}
    return Study(runs, gain, window, c_files, errors)
