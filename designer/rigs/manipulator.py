"""``[rig] kind = "manipulator"``: the simulated single-link manipulator of DESIGN.md §4.

Only parsed and validated here; the CasADi model that uses it lives in
``verification/plants/manipulator.py``. Motor-side units: the controller's nominal inertia
M0 is the link's inertia seen through a reduction N_g = J_link / M0, J_link = m·L²/3, so
gravity acts as K_g·sin q with K_g = m·g·L / (2·N_g).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

from rftc.designer.rigs.fields import Load, Reference, Sinusoid, load, positive, reference, sinusoids
from rftc.designer.rigs.sensors import Sensor, parse_sensor
from rftc.designer.table import Table


@dataclass(frozen=True)
class ManipulatorRig:
    """Parameters of the simulated manipulator; see DESIGN.md §4 for their reading.

    Torques (disturbance amplitudes, load) in N·m at the motor; the reference amplitude
    in degrees.
    """

    link_mass: Fraction
    link_length: Fraction
    gravity: Fraction
    inertia_ratio: Fraction  # true M / M0
    viscous: Fraction  # b
    coulomb: Fraction  # F_c
    coulomb_velocity: Fraction  # v_eps of tanh(q̇ / v_eps)
    disturbance: tuple[Sinusoid, ...]
    load: Load | None
    reference: Reference
    duration: Fraction
    sensor: Sensor
    kind: ClassVar[str] = "manipulator"
    channels: ClassVar[int] = 1
    encoder_span: ClassVar[float] = 2 * math.pi  # rad: an encoder's counts are per revolution

    def link_inertia(self) -> Fraction:
        """J_link = m·L²/3, a uniform rod about its end."""
        return self.link_mass * self.link_length**2 / 3

    def reduction(self, m0: Fraction) -> Fraction:
        """N_g = J_link / M0."""
        return self.link_inertia() / m0

    def gravity_gain(self, m0: Fraction) -> Fraction:
        """K_g = m·g·L / (2·N_g), the gravity torque amplitude at the motor."""
        return self.link_mass * self.gravity * self.link_length / 2 / self.reduction(m0)


def parse_manipulator(table: Table, n: int, m: int) -> ManipulatorRig:
    """The manipulator's ``[rig]`` keys (README, "The spec"); n = 2 is checked by verification."""
    dist = sinusoids(table.array("disturbance", required=False), table.field("disturbance"))
    torque = load(table.table("load", required=False), "torque")
    ref = reference(table.table("reference"), "amplitude_deg")
    sensor = parse_sensor(table.table("sensor", required=False))
    rig = ManipulatorRig(
        link_mass=positive(table, "link_mass"),
        link_length=positive(table, "link_length"),
        gravity=positive(table, "gravity", allow_zero=True),
        inertia_ratio=positive(table, "inertia_ratio"),
        viscous=positive(table, "viscous", allow_zero=True),
        coulomb=positive(table, "coulomb", allow_zero=True),
        coulomb_velocity=positive(table, "coulomb_velocity"),
        disturbance=dist,
        load=torque,
        reference=ref,
        duration=positive(table, "duration"),
        sensor=sensor,
    )
    table.finish()
    return rig
