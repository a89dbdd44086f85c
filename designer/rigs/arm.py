"""``[rig] kind = "arm"``: the planar J-link arm of DESIGN.md §4, ``designer/rigs/arm_model.py``'s M, C, G.

Only parsed and validated here; the CasADi model is ``verification/plants/arm.py``. Joint
side, SI units: q_j is joint j's angle [rad] (relative to link j − 1), τ_j its torque
[N·m]; the true arm is

    M(q)·q̈ + C(q, q̇)·q̇ + G(q) + b∘q̇ + F_c∘tanh(q̇/v_ε) = τ + load(t) + w(t),

every term per joint. The ``[[rig.joints]]`` entries describe the *nominal* arm, the one a
controller's M0(q) may read (:meth:`ArmRig.nominal`); the true arm has its masses,
inertias and armatures times ``inertia_ratio`` (:meth:`ArmRig.true_arm`), so its M, C and
G are that ratio times the nominal ones: the model error the lumped disturbance absorbs,
as the single link's ratio 0.8. Every joint reads its angle through its own sensor of the
rig's ``[rig.sensor]`` kind (its own noise draws; the same bits, offset and delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

from rftc.designer.errors import SpecError
from rftc.designer.numbers import parse_number
from rftc.designer.rigs.arm_model import ArmParams, Link
from rftc.designer.rigs.fields import Load, Reference, Sinusoid, load, positive, reference, sinusoids
from rftc.designer.rigs.sensors import Sensor, parse_sensor
from rftc.designer.table import Table

MAX_JOINTS = 6  # the closed-form M has O(J⁴) terms and the plant's RK4 step inlines four solves
DEFAULT_COULOMB_VELOCITY = Fraction(5, 1000)  # rad/s, the single link's smoothing


@dataclass(frozen=True)
class ArmJoint:
    """One joint: its link (nominal, exact), friction, disturbance, load and reference.

    Torques in N·m at the joint; the reference amplitude in degrees.
    """

    link: Link  # of Fractions
    viscous: Fraction  # b_j, N·m·s/rad
    coulomb: Fraction  # F_c,j, N·m
    coulomb_velocity: Fraction  # v_ε,j of tanh(q̇_j/v_ε,j), rad/s
    disturbance: tuple[Sinusoid, ...]  # w_j(t), N·m
    load: Load | None  # a torque step on joint j
    reference: Reference  # q_r,j = A_j·sin(2π f_j t)


@dataclass(frozen=True)
class ArmRig:
    """The arm's joints, gravity, model error, horizon and sensor (DESIGN.md §4)."""

    joints: tuple[ArmJoint, ...]
    gravity: tuple[Fraction, Fraction]  # (g_x, g_y), m/s², base frame: q = 0 stretches the arm along +x
    inertia_ratio: Fraction  # true masses, inertias and armatures / the nominal ones
    duration: Fraction
    sensor: Sensor  # each joint has its own of this kind
    kind: ClassVar[str] = "arm"
    encoder_span: ClassVar[float] = 2 * math.pi  # rad: an encoder's counts are per revolution

    @property
    def channels(self) -> int:
        """J: torques in, angles out."""
        return len(self.joints)

    # The single-channel view of the Rig protocol is joint 0's; a multi-joint loop reads joints[j].
    @property
    def reference(self) -> Reference:
        return self.joints[0].reference

    @property
    def load(self) -> Load | None:
        return self.joints[0].load

    def nominal(self) -> ArmParams:
        """The arm as the ``[[rig.joints]]`` describe it, exact (Fractions)."""
        return ArmParams(tuple(j.link for j in self.joints), self.gravity)

    def true_arm(self) -> ArmParams:
        """The simulated arm: masses, inertias and armatures times ``inertia_ratio``."""
        g = self.inertia_ratio
        links = tuple(Link(k.length, g * k.mass, k.com, g * k.inertia, g * k.armature) for k in (j.link for j in self.joints))
        return ArmParams(links, self.gravity)


def _gravity(table: Table) -> tuple[Fraction, Fraction]:
    raw = table.array("gravity")
    if len(raw) != 2:
        raise SpecError(table.field("gravity"), "must be [g_x, g_y], two numbers in m/s^2 in the arm's plane", raw)
    return parse_number(raw[0], f"{table.field('gravity')}[0]"), parse_number(raw[1], f"{table.field('gravity')}[1]")


def _joint(table: Table) -> ArmJoint:
    length, mass = positive(table, "length"), positive(table, "mass")
    com = positive(table, "com", allow_zero=True, default=length / 2)
    # > 0, not ≥ 0: Σ I_i·(rotation Jacobian)ᵀ(…) alone makes M positive definite at every q
    inertia = positive(table, "inertia", default=mass * length**2 / 12)
    armature = positive(table, "armature", allow_zero=True, default=Fraction(0))
    joint = ArmJoint(
        link=Link(length, mass, com, inertia, armature),
        viscous=positive(table, "viscous", allow_zero=True, default=Fraction(0)),
        coulomb=positive(table, "coulomb", allow_zero=True, default=Fraction(0)),
        coulomb_velocity=positive(table, "coulomb_velocity", default=DEFAULT_COULOMB_VELOCITY),
        disturbance=sinusoids(table.array("disturbance", required=False), table.field("disturbance")),
        load=load(table.table("load", required=False), "torque"),
        reference=reference(table.table("reference"), "amplitude_deg"),
    )
    table.finish()
    return joint


def parse_arm(table: Table, n: int, m: int) -> ArmRig:
    """The arm's ``[rig]`` keys (README, "The spec"); n = 2 is checked by verification."""
    raw = table.array("joints")
    if not 1 <= len(raw) <= MAX_JOINTS:
        raise SpecError(table.field("joints"), f"must list 1 to {MAX_JOINTS} joints, one table each", len(raw))
    joints = tuple(_joint(Table(item, f"{table.field('joints')}[{i}]")) for i, item in enumerate(raw))
    rig = ArmRig(
        joints=joints,
        gravity=_gravity(table),
        inertia_ratio=positive(table, "inertia_ratio", default=Fraction(1)),
        duration=positive(table, "duration"),
        sensor=parse_sensor(table.table("sensor", required=False)),
    )
    table.finish()
    return rig
