"""The paper's experiments on the simulated rig (DESIGN.md §4) and their signals.

Experiment 1 (offload): A from the rig (5°), the rig's duration (6 s), no load.
Experiment 2 (onload): as 1, plus the rig's load torque on [start, stop), switched at
samples. Experiment 3 (gain robustness): A = 8°, controller and observer built with
ψ0/f (μ̂ = f·M0) while the plant keeps the true M0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design, derive
from rftc.designer.errors import SpecError
from rftc.designer.rig import RigSpec
from rftc.designer.spec import Spec
from rftc.verification.plants import Plant, manipulator_plant
from rftc.verification.reference import ReferenceController
from rftc.verification.reference_loop import Signals, Trajectory, simulate

BAND_START = Fraction(2)  # s; the paper's steady-state window is t ∈ [2, 6] s
SUBSTEPS = 4  # RK4 steps of the plant per sample; see README (verification) for the choice


@dataclass(frozen=True)
class Experiment:
    """One run of the rig: reference, horizon, load on or off, controller gain factor."""

    number: int
    amplitude_deg: Fraction
    frequency: Fraction
    duration: Fraction
    load: bool = False
    gain_factor: Fraction = Fraction(1)  # f in μ̂ = f·μ (experiment 3)

    @property
    def band_window(self) -> tuple[float, float]:
        return float(BAND_START), float(self.duration)


def require_rig(spec: Spec) -> RigSpec:
    """The spec's rig, or a SpecError saying why the manipulator needs one."""
    if spec.rig is None:
        raise SpecError("rig", "is required to run the manipulator experiments (DESIGN.md §4); add a [rig] section")
    if spec.n != 2:
        raise SpecError("plant.order", "must be 2 for the manipulator rig (q'' = psi0*tau + xi)", spec.n)
    return spec.rig


def paper_experiment(spec: Spec, number: int, gain_factor: Fraction = Fraction(1)) -> Experiment:
    """Experiment 1, 2 or 3 of the paper, on the spec's rig."""
    rig = require_rig(spec)
    if number == 1:
        return Experiment(1, rig.reference_amplitude_deg, rig.reference_frequency, rig.duration)
    if number == 2:
        return Experiment(2, rig.reference_amplitude_deg, rig.reference_frequency, rig.duration, load=True)
    if number == 3:
        return Experiment(3, Fraction(8), rig.reference_frequency, rig.duration, gain_factor=gain_factor)
    raise SpecError("experiment", "must be 1, 2 or 3", number)


def sample_count(duration: Fraction, ts: Fraction) -> int:
    """K = ⌊duration / Ts⌋, exactly (60 000 for 6 s at 1e-4 s)."""
    return math.floor(duration / ts)


def sinusoid_reference(n: int, amplitude: float, frequency: float, t: np.ndarray) -> np.ndarray:
    """r = A·sin(2πft) and its analytic derivatives r^(i) = A·ω^i·sin(ωt + iπ/2), (K, n+1)."""
    omega = 2 * math.pi * frequency
    cols = [amplitude * omega**i * np.sin(omega * t + i * math.pi / 2) for i in range(n + 1)]
    return np.stack(cols, axis=1)


def load_schedule(rig: RigSpec, ts: Fraction, samples: int) -> np.ndarray:
    """The load torque per sample: on for start ≤ k·Ts < stop, decided in exact arithmetic."""
    k = np.arange(samples)
    first, last = math.ceil(rig.load_start / ts), math.ceil(rig.load_stop / ts)
    return np.where((k >= first) & (k < last), float(rig.load_torque), 0.0)


def experiment_signals(spec: Spec, exp: Experiment) -> Signals:
    """t_k = k·Ts, the sinusoid reference in rad, and the load schedule."""
    rig = require_rig(spec)
    samples = sample_count(exp.duration, spec.ts)
    t = np.arange(samples) * float(spec.ts)
    r = sinusoid_reference(spec.n, math.radians(float(exp.amplitude_deg)), float(exp.frequency), t)
    load = load_schedule(rig, spec.ts, samples) if exp.load else np.zeros(samples)
    return Signals(t, r, load)


def rig_plant(spec: Spec, substeps: int = SUBSTEPS) -> Plant:
    """The manipulator with the spec's true M0 = 1/ψ0."""
    return manipulator_plant(require_rig(spec), 1 / spec.psi0, spec.ts, substeps)


def detuned(design: Design, gain_factor: Fraction) -> Design:
    """The design rebuilt with ψ0/f: the controller and observer believe M0 is f·M0."""
    if gain_factor == 1:
        return design
    return derive(dataclasses.replace(design.spec, psi0=design.spec.psi0 / gain_factor))


def run_experiment(design: Design, exp: Experiment, substeps: int = SUBSTEPS) -> Trajectory:
    """The reference closed loop of one experiment; the plant always keeps the true M0."""
    plant = rig_plant(design.spec, substeps)
    controller = ReferenceController.from_design(detuned(design, exp.gain_factor))
    return simulate(controller, plant, experiment_signals(design.spec, exp))


def error_band(traj: Trajectory, window: tuple[float, float]) -> tuple[float, float]:
    """(min, max) of the tracking error q − q_r over ``window``, in degrees."""
    mask = (traj.t >= window[0]) & (traj.t <= window[1])
    if not mask.any():
        raise ValueError(f"no samples in window {window}")
    err = np.degrees(traj.error[mask])
    return float(err.min()), float(err.max())
