"""The arm's experiments and verification for a multi-joint design (``rftc build``).

Experiments (C in the loop on the rig's true arm read through the rig's sensor, from rest
at q = 0):
1. offload: joint j tracks A_j·sin(2π f_j t) (its ``[[rig.joints]]`` reference: the two
   joints at different frequencies); 2. onload: as 1 plus each joint's load step
   (the elbow's in the example); 3. the gain factor: M0 replaced by f·M0 in the law and
   the observers, f ∈ :data:`GAIN_FACTORS`. Each run is reported per joint: the peak
   error over the window [2 s, duration] and the torque's roughness rms(Δτ)/rms(τ) there.
Variants: the design, the same laws with M0 decentralised (the nominal M(0)'s diagonal),
the linear baseline (eq. 21) with the design's M0, and the linear baseline decentralised.

The C's verification is ``pipeline.verify_joints`` (``checks.verify_joints_design``), on
:func:`ideal_plant` over twice :data:`CLOSED_LOOP_S`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.arm_model import ArmParams, Link
from rftc.designer.codegen import generate_files
from rftc.designer.errors import SpecError
from rftc.designer.joints import Inertia, JointsDesign, derive_joints
from rftc.designer.sensors import IDEAL
from rftc.verification.joints_cloop import ArmRun, JointsCLoop
from rftc.verification.joints_loop import sinusoids
from rftc.verification.plant_arm import arm_plant
from rftc.verification.plant_kinds import MAX_SAMPLES, MIN_SAMPLES, plant_kind
from rftc.verification.plants import Plant, PlantKind
from rftc.verification.sensors import noise_sequence

GAIN_FACTORS = (0.85, 0.9, 1.0, 5.0)  # the paper's experiment 3
SUBSTEPS = 4
CLOSED_LOOP_S = 0.3  # the Python reference loop's horizon (about 1 s of wall time)
CLOSED_LOOP_TOL = 1e-6  # max |q_C − q_ref| relative to the largest reference amplitude


def run_samples(design: JointsDesign) -> int:
    """Samples of an experiment: the rig's duration."""
    return int(round(float(design.spec.rig.duration) / float(design.spec.ts)))


def experiment_window(design: JointsDesign) -> tuple[float, float]:
    """The window the metrics are taken over: [2 s, duration] (the paper's), or the second
    half of a run of 4 s or less."""
    duration = float(design.spec.rig.duration)
    return (2.0, duration) if duration > 4 else (duration / 2, duration)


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
    from rftc.designer.arm_model import inertia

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
    from rftc.designer.arm_model import inertia
    from rftc.verification.reference import nominal_inertia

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


def ideal_plant(design: JointsDesign) -> Plant:
    """The rig's arm read through an ideal sensor: what the verification compares on."""
    rig = design.spec.rig
    return arm_plant(dataclasses.replace(rig, sensor=IDEAL), float(design.spec.ts), SUBSTEPS)
