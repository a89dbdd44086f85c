"""Pieces every ``[rig]`` kind is made of: sinusoids, the reference, a load, positive numbers.

Only parsed and validated here (designer stays pure); what they mean in a simulation is
up to the kind's model in ``verification/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from rftc.designer.errors import SpecError
from rftc.designer.table import Table


@dataclass(frozen=True)
class Sinusoid:
    """A·sin(2π·f·t + φ), in the units of the kind's disturbance."""

    amplitude: Fraction
    frequency: Fraction  # Hz
    phase: Fraction  # rad


@dataclass(frozen=True)
class Reference:
    """r = A·sin(2π·f·t); A in the kind's display unit of its output (degrees for an angle)."""

    amplitude: Fraction
    frequency: Fraction  # Hz


@dataclass(frozen=True)
class Load:
    """A step on start ≤ t < stop (experiment 2): added to u for the manipulator (a torque),
    to x^(n) for the chain (a step in ξ); in the units of what it is added to."""

    value: Fraction
    start: Fraction  # s
    stop: Fraction  # s


def positive(table: Table, key: str, *, allow_zero: bool = False, default: Fraction | None = None) -> Fraction:
    """A number > 0 (or ≥ 0 with ``allow_zero``), else a SpecError naming the field."""
    value = table.number(key, default)
    if value < 0 or (value == 0 and not allow_zero):
        raise SpecError(table.field(key), "must be >= 0" if allow_zero else "must be > 0", str(value))
    return value


def sinusoids(items: list[Any] | None, field: str) -> tuple[Sinusoid, ...]:
    """An array of ``{amplitude, frequency, phase = 0}`` tables; ``field`` names the array."""
    out = []
    for i, item in enumerate(items or []):
        sub = Table(item, f"{field}[{i}]")
        out.append(Sinusoid(sub.number("amplitude"), positive(sub, "frequency", allow_zero=True), sub.number("phase", Fraction(0))))
        sub.finish()
    return tuple(out)


def reference(table: Table | None, amplitude_key: str, default: Reference | None = None) -> Reference:
    """``{<amplitude_key>, frequency}``; the whole table may default when ``default`` is given."""
    if table is None:
        assert default is not None, "a kind without a default reference reads it with required=True"
        return default
    amplitude = positive(table, amplitude_key, allow_zero=True, default=default.amplitude if default else None)
    frequency = positive(table, "frequency", allow_zero=True, default=default.frequency if default else None)
    table.finish()
    return Reference(amplitude, frequency)


def load(table: Table | None, value_key: str) -> Load | None:
    """``{<value_key>, start, stop}`` with start < stop, or None when the table is absent."""
    if table is None:
        return None
    value = table.number(value_key)
    start = positive(table, "start", allow_zero=True)
    stop = positive(table, "stop", allow_zero=True)
    if stop <= start:
        raise SpecError(table.field("stop"), f"must be later than {table.field('start')}", str(stop))
    table.finish()
    return Load(value, start, stop)
