"""The paper's experiments on the simulated rig, for a design and its linear baseline.

Experiment 1 (offload, ideal sensor and 2^16-count encoder), experiment 2 (onload),
experiment 3 (gain factor f ∈ F_VALUES), and a bisection for the interval of f around 1
that keeps each loop stable, beside the interval the linear model predicts for the
baseline. Everything is measured on the CasADi reference closed loop.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design, derive
from rftc.verification.disturbance import lumped_disturbance
from rftc.verification.experiments import Experiment, detuned, experiment_signals, paper_experiment, rig_plant, run_experiment
from rftc.verification.linear_check import margins, predicted_interval
from rftc.verification.metrics import RunMetrics, run_metrics
from rftc.verification.reference_loop import Trajectory
from rftc.verification.stability_interval import Interval, interval_around_one

F_VALUES = (Fraction(85, 100), Fraction(9, 10), Fraction(1), Fraction(5))  # the paper's Fig. 7
ENCODER_BITS = 16
#: Keys of the comparisons run_suite makes besides the f-sweep, in report order.
COMPARISON_KEYS = ("offload", f"offload_encoder{ENCODER_BITS}", "onload")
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
        if not (d.stable and b.stable) or d.band_width_deg == 0:
            return None
        return b.band_width_deg / d.band_width_deg


@dataclass(frozen=True)
class Sweep:
    comparisons: tuple[Comparison, ...]
    design_interval: Interval
    baseline_interval: Interval
    linear_interval: Interval | None  # python-control's prediction for the baseline
    linear_margins: tuple[tuple[float | None, float | None], float | None] | None  # gain interval, phase margin


@dataclass(frozen=True)
class Suite:
    design: Design
    baseline: Design
    comparisons: tuple[Comparison, ...]
    sweep: Sweep
    seconds: float


def describe(exp: Experiment) -> str:
    """The reference and horizon of an experiment, in words, from its own values."""
    return f"{float(exp.amplitude_deg):g}°, {float(exp.frequency):g} Hz, {float(exp.duration):g} s"


def _run(design: Design, exp: Experiment) -> Run:
    traj = run_experiment(design, exp)
    signals = experiment_signals(design.spec, exp)
    xi = lumped_disturbance(rig_plant(design.spec), signals, traj, detuned(design, exp.gain_factor).spec.psi0)
    amplitude = math.radians(float(exp.amplitude_deg))
    return Run(traj, xi, run_metrics(traj, exp.band_window, amplitude, xi))


def _compare(key: str, title: str, design: Design, baseline: Design, exp: Experiment) -> Comparison:
    return Comparison(key, title, exp, _run(design, exp), _run(baseline, exp))


def with_encoder(design: Design, bits: int) -> Design:
    spec = design.spec
    assert spec.rig is not None
    return derive(dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, encoder_bits=bits)))


def stable_interval(design: Design) -> Interval:
    """f-interval around 1 in which experiment 3 (8°) stays stable, by bisection."""

    def stable(f: float) -> bool:
        exp = paper_experiment(design.spec, 3, Fraction(f).limit_denominator(10**9))
        traj = run_experiment(design, exp)
        return run_metrics(traj, exp.band_window, math.radians(float(exp.amplitude_deg))).stable

    return interval_around_one(stable, f_min=1e-2, f_max=1e2, grid=10, rel_tol=5e-3)


def run_suite(design: Design, progress: Progress = lambda _msg: None) -> Suite:
    """Every experiment of the report, for ``design`` and ``design.baseline()``."""
    start = time.perf_counter()
    baseline = design.baseline()
    spec = design.spec
    comparisons = []
    exp1, exp2 = paper_experiment(spec, 1), paper_experiment(spec, 2)
    progress("experiment 1 (offload, ideal sensor)")
    comparisons.append(_compare(COMPARISON_KEYS[0], f"Experiment 1: offload ({describe(exp1)}), ideal sensor", design, baseline, exp1))
    progress(f"experiment 1 with a 2^{ENCODER_BITS}-count encoder")
    comparisons.append(
        _compare(
            COMPARISON_KEYS[1],
            f"Experiment 1: offload ({describe(exp1)}), encoder of 2^{ENCODER_BITS} counts/rev",
            with_encoder(design, ENCODER_BITS),
            with_encoder(baseline, ENCODER_BITS),
            exp1,
        )
    )
    progress("experiment 2 (onload)")
    assert spec.rig is not None
    load = f"load of {float(spec.rig.load_torque):.4g} N·m on [{float(spec.rig.load_start):g}, {float(spec.rig.load_stop):g}) s"
    comparisons.append(_compare(COMPARISON_KEYS[2], f"Experiment 2: onload ({describe(exp2)}, {load})", design, baseline, exp2))
    progress("experiment 3 (gain factor f)")
    sweep_runs = tuple(_compare(f"gain_f{float(f):g}", f"Experiment 3: f = {float(f):g}", design, baseline, paper_experiment(spec, 3, f)) for f in F_VALUES)
    progress("bisection of the stable f-interval (design, baseline) and the linear prediction")
    linear = linear_margins = None
    if spec.codegen.scheme == "euler":
        assert spec.rig is not None
        linear = predicted_interval(baseline, spec.rig)
        m = margins(baseline, spec.rig, 1.0)
        linear_margins = (m.gain_interval, m.phase_margin_deg)
    sweep = Sweep(sweep_runs, stable_interval(design), stable_interval(baseline), linear, linear_margins)
    return Suite(design, baseline, tuple(comparisons), sweep, time.perf_counter() - start)
