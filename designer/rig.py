"""The ``[rig]`` section: the simulated single-link manipulator of DESIGN.md §4.

Only parsed and validated here; the CasADi model that uses it lives in ``verification/``.
Motor-side units: the controller's nominal inertia M0 is the link's inertia seen through
a reduction N_g = J_link / M0, J_link = m·L²/3, so gravity acts as K_g·sin q with
K_g = m·g·L / (2·N_g).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.table import Table


@dataclass(frozen=True)
class Sinusoid:
    amplitude: Fraction  # N·m, motor side
    frequency: Fraction  # Hz
    phase: Fraction  # rad


@dataclass(frozen=True)
class RigSpec:
    """Parameters of the simulated manipulator; see DESIGN.md §4 for their reading."""

    link_mass: Fraction
    link_length: Fraction
    gravity: Fraction
    inertia_ratio: Fraction  # true M / M0
    viscous: Fraction  # b
    coulomb: Fraction  # F_c
    coulomb_velocity: Fraction  # v_eps of tanh(q̇ / v_eps)
    disturbance: tuple[Sinusoid, ...]
    load_torque: Fraction
    load_start: Fraction
    load_stop: Fraction
    reference_amplitude_deg: Fraction
    reference_frequency: Fraction
    duration: Fraction
    encoder_bits: int  # 0 is the ideal sensor

    def reduction(self, m0: Fraction) -> Fraction:
        """N_g = J_link / M0 with J_link = m·L²/3."""
        return self.link_mass * self.link_length**2 / 3 / m0

    def gravity_gain(self, m0: Fraction) -> Fraction:
        """K_g = m·g·L / (2·N_g), the gravity torque amplitude at the motor."""
        return self.link_mass * self.gravity * self.link_length / 2 / self.reduction(m0)


def _positive(table: Table, key: str, *, allow_zero: bool = False, default: Fraction | None = None) -> Fraction:
    value = table.number(key, default)
    assert value is not None
    if value < 0 or (value == 0 and not allow_zero):
        raise SpecError(table.field(key), "must be >= 0" if allow_zero else "must be > 0", str(value))
    return value


def parse_rig(table: Table) -> RigSpec:
    dist = []
    for i, item in enumerate(table.array("disturbance", required=False) or []):
        sub = Table(item, f"{table.field('disturbance')}[{i}]")
        dist.append(Sinusoid(sub.number("amplitude"), _positive(sub, "frequency", allow_zero=True), sub.number("phase", Fraction(0))))
        sub.finish()
    load = table.table("load", required=False)
    if load is not None:
        torque = load.number("torque")
        start = _positive(load, "start", allow_zero=True)
        stop = _positive(load, "stop", allow_zero=True)
        if stop <= start:
            raise SpecError(load.field("stop"), "must be later than rig.load.start", str(stop))
        load.finish()
    else:
        torque, start, stop = Fraction(0), Fraction(0), Fraction(0)
    ref = table.table("reference")
    amplitude = _positive(ref, "amplitude_deg", allow_zero=True)
    frequency = _positive(ref, "frequency", allow_zero=True)
    ref.finish()
    sensor = table.table("sensor", required=False)
    bits = 0
    if sensor is not None:
        kind = sensor.string("kind", "ideal", choices=("ideal", "encoder"))
        if kind == "encoder":
            bits = sensor.integer("bits", minimum=2, maximum=40)
        sensor.finish()
    rig = RigSpec(
        link_mass=_positive(table, "link_mass"),
        link_length=_positive(table, "link_length"),
        gravity=_positive(table, "gravity", allow_zero=True),
        inertia_ratio=_positive(table, "inertia_ratio"),
        viscous=_positive(table, "viscous", allow_zero=True),
        coulomb=_positive(table, "coulomb", allow_zero=True),
        coulomb_velocity=_positive(table, "coulomb_velocity"),
        disturbance=tuple(dist),
        load_torque=torque,
        load_start=start,
        load_stop=stop,
        reference_amplitude_deg=amplitude,
        reference_frequency=frequency,
        duration=_positive(table, "duration"),
        encoder_bits=bits,
    )
    table.finish()
    return rig
