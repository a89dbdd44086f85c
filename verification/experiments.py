"""The paper's experiments on the spec's rig (DESIGN.md §4) and their signals.

Experiment 1 (offload): the rig's reference (5° for the paper's rig) and duration (6 s),
no load. Experiment 2 (onload): as 1, plus the rig's load on [start, stop), switched at
samples. Experiment 3 (gain robustness): the kind's amplitude (the paper's 8° on the
manipulator), controller and observer built with ψ0/f (μ̂ = f·M0) while the plant keeps
its true input gain. Amplitudes are in the display unit of the kind's output channel.

A multi-joint design (J > 1) runs on the arm rig: joint j tracks its ``[[rig.joints]]``
sinusoid, experiment 2 adds each joint's load step, experiment 3 puts f·M0 in the law and
the observers (:func:`scaled`), f ∈ :data:`GAIN_FACTORS` (the paper's F_VALUES); every run
is reported per joint over the same band window (:func:`joint_metrics`). The suite of those
runs, C in the loop, is ``suite.run_study``; the C's verification ``pipeline.verify_joints``
on :func:`ideal_plant` over twice :data:`CLOSED_LOOP_S`.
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
from rftc.designer.joints import Inertia, JointsDesign, derive_joints
from rftc.designer.rigs.arm_model import ArmParams, Link, inertia
from rftc.designer.rigs.registry import Rig
from rftc.designer.rigs.sensors import IDEAL, Sensor
from rftc.designer.spec.model import Spec
from rftc.verification.harness.joints_cloop import ArmRun
from rftc.verification.harness.joints_loop import sinusoids
from rftc.verification.paper_facts import BAND_START, F_VALUES
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.kinds import MAX_SAMPLES, MIN_SAMPLES, PLANT_KINDS, check_duration, plant_kind
from rftc.verification.plants.kinds import rig_plant as _kind_plant
from rftc.verification.plants.model import Channel, Plant, PlantKind
from rftc.verification.plants.sensors import noise_sequence
from rftc.verification.reference.compiled import LoopKey
from rftc.verification.reference.law import ReferenceController, nominal_inertia
from rftc.verification.reference.loop import Signals, Trajectory, simulate

SUBSTEPS = 4  # RK4 steps of the plant per sample; see README (verification) for the choice
GAIN_FACTORS = tuple(float(f) for f in F_VALUES)  # experiment 3's f on the arm
CLOSED_LOOP_S = 0.3  # a multi-joint verification's closed loop (the Python reference's horizon, about 1 s of wall time)
CLOSED_LOOP_TOL = 1e-6  # max |q_C − q_ref| relative to the largest reference amplitude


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
        return band_window(self.duration)


def band_window(duration: Fraction) -> tuple[float, float]:
    """The paper's steady-state window [2 s, duration]; [duration/2, duration] for a
    horizon of 4 s or less, so that a short run still has one."""
    return float(min(BAND_START, duration / 2)), float(duration)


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


# --- a multi-joint design on the arm rig


def run_samples(design: JointsDesign) -> int:
    """Samples of an experiment: the rig's duration."""
    return int(round(float(design.spec.rig.duration) / float(design.spec.ts)))


def experiment_window(design: JointsDesign) -> tuple[float, float]:
    """The arm's band window: :func:`band_window` of the rig's duration, as for one joint."""
    return band_window(design.spec.rig.duration)


def rig_references(design: JointsDesign, samples: int) -> np.ndarray:
    rig = design.spec.rig
    amps = [float(j.reference.amplitude) * math.pi / 180 for j in rig.joints]
    return sinusoids(amps, [float(j.reference.frequency) for j in rig.joints], design.n, float(design.spec.ts), samples)


def rig_loads(design: JointsDesign, samples: int) -> np.ndarray:
    rig, ts = design.spec.rig, float(design.spec.ts)
    t = np.arange(samples) * ts
    out = np.zeros((samples, design.J))
    for j, joint in enumerate(rig.joints):
        if joint.load is not None:
            out[:, j] = np.where((t >= float(joint.load.start)) & (t < float(joint.load.stop)), float(joint.load.value), 0.0)
    return out


def has_load(design: JointsDesign) -> bool:
    return any(j.load is not None for j in design.spec.rig.joints)


def decentralised(design: JointsDesign) -> JointsDesign:
    """The same laws with M0 the nominal arm's M(0) diagonal: no coupling in τ or in a."""
    m = inertia([Fraction(0)] * design.J, design.spec.rig.nominal(), _ExactCos())
    diag = tuple(tuple(m[i][j] if i == j else Fraction(0) for j in range(design.J)) for i in range(design.J))
    return derive_joints(design.spec.with_inertia(Inertia("diagonal", diag)))


class _ExactCos:
    """cos/sin at 0 exactly (M(0) in Fractions)."""

    @staticmethod
    def cos(x: object) -> Fraction:
        if x != 0:
            raise ValueError("exact cos only at 0")
        return Fraction(1)

    @staticmethod
    def sin(x: object) -> Fraction:
        if x != 0:
            raise ValueError("exact sin only at 0")
        return Fraction(0)


def scaled(design: JointsDesign, f: Fraction) -> JointsDesign:
    """The design with f·M0 in the law and the observers (experiment 3)."""
    spec = design.spec
    if spec.inertia.kind == "model":
        assert spec.model is not None
        links = tuple(Link(k.length, f * k.mass, k.com, f * k.inertia, f * k.armature) for k in spec.model.links)
        return derive_joints(dataclasses.replace(spec, model=ArmParams(links, spec.model.gravity)))
    assert spec.inertia.matrix is not None
    m = tuple(tuple(f * v for v in row) for row in spec.inertia.matrix)
    return derive_joints(spec.with_inertia(Inertia(spec.inertia.kind, m)))


def gain_error_range(design: JointsDesign, m0: JointsDesign) -> tuple[float, float]:
    """The least and largest eigenvalue of M_true(q)⁻¹·M0(q) over q_1..q_{J−1} on a grid
    (M depends on q only through the angles between links): the gain factors the lumped
    disturbance must absorb, f = 1 when M0 is exact (the single link's f of experiment 3)."""
    true = design.spec.rig.true_arm().map(float)
    m0_of = nominal_inertia(m0)
    lo, hi = math.inf, -math.inf
    for angle in np.linspace(-math.pi, math.pi, 73):
        q = np.array([0.0] + [angle] * (design.J - 1))
        eig = np.linalg.eigvals(np.linalg.solve(np.array(inertia(list(q), true, math)), m0_of(q))).real
        lo, hi = min(lo, float(eig.min())), max(hi, float(eig.max()))
    return lo, hi


@dataclass(frozen=True)
class JointMetrics:
    peak_error: float  # rad, over the window
    roughness: float  # rms(Δτ)/rms(τ) over the window
    finite: bool


def joint_metrics(run: ArmRun, ts: float, window: tuple[float, float]) -> list[JointMetrics]:
    t = np.arange(run.q.shape[0]) * ts
    inside = (t >= window[0]) & (t <= window[1])
    out = []
    for j in range(run.q.shape[1]):
        e, u = run.error[inside, j], run.tau[inside, j]
        finite = bool(np.all(np.isfinite(run.q[:, j])) and np.all(np.isfinite(run.tau[:, j])))
        rms = float(np.sqrt(np.mean(u**2))) if finite else math.nan
        out.append(
            JointMetrics(float(np.max(np.abs(e))) if finite else math.inf, float(np.sqrt(np.mean(np.diff(u) ** 2))) / rms if rms > 0 else math.nan, finite)
        )
    return out


def arm_kind(design: JointsDesign) -> PlantKind:
    """The arm rig's plant kind (its channels' units and words), as one joint sees it."""
    return plant_kind(dataclasses.replace(design.spec.joints[0], rig=design.spec.rig))


def check_run(design: JointsDesign) -> None:
    """The arm rig's rules as for one joint (plant.order 2, the run's length, every sinusoid
    below Nyquist), and CLOSED_LOOP_S of MIN_SAMPLES to MAX_SAMPLES samples, or a
    SpecError; before any array is made."""
    arm_kind(design)
    ts = design.spec.ts
    horizon = Fraction(str(CLOSED_LOOP_S))
    if not MIN_SAMPLES * ts <= horizon <= MAX_SAMPLES * ts:
        rule = (
            f"must lie in [{CLOSED_LOOP_S / MAX_SAMPLES:g}, {CLOSED_LOOP_S / MIN_SAMPLES:g}] s: a multi-joint verification's closed loop runs {CLOSED_LOOP_S} s"
        )
        raise SpecError("sampling.period", f"{rule}, {MIN_SAMPLES} to {MAX_SAMPLES} samples", f"{float(ts):g}")


def ideal_plant(design: JointsDesign) -> Plant:
    """The rig's arm read through an ideal sensor: what the verification compares on."""
    rig = design.spec.rig
    return arm_plant(dataclasses.replace(rig, sensor=IDEAL), float(design.spec.ts), SUBSTEPS)
