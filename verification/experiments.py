"""The paper's experiments on the spec's rig (DESIGN.md §4) and their signals.

Experiment 1 (offload): the rig's reference (5° for the paper's rig) and duration (6 s),
no load. Experiment 2 (onload): as 1, plus the rig's load on [start, stop), switched at
samples. Experiment 3 (gain robustness): the kind's amplitude (the paper's 8° on the
manipulator), controller and observer built with ψ0/f (μ̂ = f·M0) while the plant keeps
its true input gain. Amplitudes are in the display unit of the kind's output channel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np

from rftc.designer.design import Design, derive
from rftc.designer.errors import SpecError
from rftc.designer.rig import Rig
from rftc.designer.sensors import IDEAL, Sensor
from rftc.designer.spec import Spec
from rftc.verification.paper_facts import BAND_START
from rftc.verification.plant_kinds import PLANT_KINDS, check_duration, plant_kind
from rftc.verification.plant_kinds import rig_plant as _kind_plant
from rftc.verification.plants import Channel, Plant
from rftc.verification.reference import ReferenceController
from rftc.verification.reference_c import LoopKey
from rftc.verification.reference_loop import Signals, Trajectory, simulate
from rftc.verification.sensors import noise_sequence

SUBSTEPS = 4  # RK4 steps of the plant per sample; see README (verification) for the choice


@dataclass(frozen=True)
class Experiment:
    """One run of the rig: reference, horizon, load on or off, controller gain factor."""

    number: int
    kind: str  # the rig's kind: its channels give the amplitude's unit
    amplitude: Fraction  # display unit of the kind's output (degrees for the manipulator)
    frequency: Fraction
    duration: Fraction
    load: bool = False
    gain_factor: Fraction = Fraction(1)  # f in μ̂ = f·μ (experiment 3)

    @property
    def channel(self) -> Channel:
        return PLANT_KINDS[self.kind].output

    @property
    def amplitude_model(self) -> float:
        """The amplitude in model units (radians for an angle)."""
        return float(self.amplitude) * self.channel.inverse

    @property
    def band_window(self) -> tuple[float, float]:
        """The paper's steady-state window [2 s, duration]; [duration/2, duration] for a
        horizon of 4 s or less, so that a short run still has one."""
        return float(min(BAND_START, self.duration / 2)), float(self.duration)


def require_rig(spec: Spec) -> Rig:
    """The spec's rig once its kind has accepted the spec, or a SpecError saying why not."""
    plant_kind(spec)
    assert spec.rig is not None
    return spec.rig


def paper_experiment(spec: Spec, number: int, gain_factor: Fraction = Fraction(1)) -> Experiment:
    """Experiment 1, 2 or 3 of the paper, on the spec's rig."""
    kind = plant_kind(spec)
    assert spec.rig is not None
    rig, ref = spec.rig, spec.rig.reference
    if number == 1:
        return Experiment(1, kind.key, ref.amplitude, ref.frequency, rig.duration)
    if number == 2:
        return Experiment(2, kind.key, ref.amplitude, ref.frequency, rig.duration, load=True)
    if number == 3:
        return Experiment(3, kind.key, kind.gain_experiment_amplitude(rig), ref.frequency, rig.duration, gain_factor=gain_factor)
    raise SpecError("experiment", "must be 1, 2 or 3", number)


def sample_count(duration: Fraction, ts: Fraction) -> int:
    """K = ⌊duration / Ts⌋, exactly (60 000 for 6 s at 1e-4 s)."""
    return math.floor(duration / ts)


def sinusoid_reference(n: int, amplitude: float, frequency: float, t: np.ndarray) -> np.ndarray:
    """r = A·sin(2πft) and its analytic derivatives r^(i) = A·ω^i·sin(ωt + iπ/2), (K, n+1)."""
    omega = 2 * math.pi * frequency
    cols = [amplitude * omega**i * np.sin(omega * t + i * math.pi / 2) for i in range(n + 1)]
    return np.stack(cols, axis=1)


def load_schedule(rig: Rig, ts: Fraction, samples: int) -> np.ndarray:
    """The load per sample: on for start ≤ k·Ts < stop, decided in exact arithmetic (0 without a load)."""
    if rig.load is None:
        return np.zeros(samples)
    k = np.arange(samples)
    first, last = math.ceil(rig.load.start / ts), math.ceil(rig.load.stop / ts)
    return np.where((k >= first) & (k < last), float(rig.load.value), 0.0)


def experiment_signals(spec: Spec, exp: Experiment) -> Signals:
    """t_k = k·Ts, the sinusoid reference in model units, the load schedule, the sensor's draws.

    The gain factor is the controller's, so the runs of a bisection share one set of
    signals: made once per process (read-only arrays, so that no run can change another's).
    """
    return _signals(spec, dataclasses.replace(exp, gain_factor=Fraction(1)))


@lru_cache(maxsize=16)
def _signals(spec: Spec, exp: Experiment) -> Signals:
    rig = require_rig(spec)
    plant_kind(spec)  # the rig's rules (its run's length, the Nyquist rate) before any array is made
    check_duration(exp.duration, spec.ts)
    samples = sample_count(exp.duration, spec.ts)
    t = np.arange(samples) * float(spec.ts)
    r = sinusoid_reference(spec.n, exp.amplitude_model, float(exp.frequency), t)
    load = load_schedule(rig, spec.ts, samples) if exp.load else np.zeros(samples)
    signals = Signals(t, r, load, noise_sequence(rig.sensor, samples))
    for a in (t, r, load, signals.noise):
        if a is not None:
            a.setflags(write=False)
    return signals


def rig_plant(spec: Spec, substeps: int = SUBSTEPS) -> Plant:
    """The spec's rig with its true parameters (for the manipulator, the true M0 = 1/ψ0)."""
    return _kind_plant(spec, substeps)


def with_sensor(spec: Spec, sensor: Sensor) -> Spec:
    """The spec with its rig's sensor replaced."""
    assert spec.rig is not None
    return dataclasses.replace(spec, rig=dataclasses.replace(spec.rig, sensor=sensor))


def ideal_sensor(spec: Spec) -> Spec:
    """The spec with an ideal sensor (what the C-against-reference comparisons use)."""
    return with_sensor(spec, IDEAL) if spec.rig is not None else spec


def detuned(design: Design, gain_factor: Fraction) -> Design:
    """The design rebuilt with ψ0/f: the controller and observer believe M0 is f·M0."""
    if gain_factor == 1:
        return design
    return derive(dataclasses.replace(design.spec, psi0=design.spec.psi0 / gain_factor))


def run_experiment(design: Design, exp: Experiment, substeps: int = SUBSTEPS, stop: Callable[[Trajectory], bool] | None = None) -> Trajectory:
    """The reference closed loop of one experiment; the plant always keeps its true gain.
    ``stop``: see ``reference_loop.simulate``."""
    plant = rig_plant(design.spec, substeps)
    controller = ReferenceController.from_design(detuned(design, exp.gain_factor))
    return simulate(controller, plant, experiment_signals(design.spec, exp), stop)


def reference_key(design: Design, exp: Experiment, substeps: int = SUBSTEPS) -> LoopKey:
    """What the compiled reference loop of :func:`run_experiment` depends on (``reference_c``)."""
    return rig_plant(design.spec, substeps).model, ReferenceController.from_design(detuned(design, exp.gain_factor)).structure


def error_band(traj: Trajectory, window: tuple[float, float], channel: Channel) -> tuple[float, float]:
    """(min, max) of the tracking error y − r over ``window``, in the channel's display unit."""
    mask = (traj.t >= window[0]) & (traj.t <= window[1])
    if not mask.any():
        raise ValueError(f"no samples in window {window}")
    err = traj.error[mask] * channel.scale
    return float(err.min()), float(err.max())
