"""The sensor of a rig (``[rig.sensor]``): a registry of kinds, each parsing its own keys.

A sensor maps the plant's true output y to the reading the controller gets. The CasADi
model of each kind is in ``verification/plants/sensors.py``, keyed by the same names (a test
fails when the two sets differ); the reference loop and the C loop both run that model
(the C is CasADi's own code generation of it), so they read the same numbers.

- ``ideal``: y itself.
- ``encoder``: 2^bits counts over the rig's encoder span (one revolution for an angle),
  with count edges at (j + 1/2 − offset)·Δ, Δ = span/2^bits: the reading is
  Δ·(⌊v/Δ + 1/2 + offset⌋ − offset), the nearest count (ties up) of an encoder whose
  zero sits ``offset`` counts (in [0, 1)) off the output's zero, the offset subtracted so
  the reading stays unbiased. With ``sigma`` the encoder reads v = y + σ·ν_k (a noisy
  angle: vibration, a noisy analogue front end).
- ``noise``: y + σ·ν_k.

ν_k are standard normal draws, one per sample, from numpy's ``default_rng(seed)`` (PCG64):
a run is reproducible from (bits, offset, sigma, seed, delay). Every kind takes
``delay``: the controller reads at sample k what the sensor measured at sample k − delay
(the first measurement before that).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar, Protocol

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction
from rftc.designer.table import Table

MAX_DELAY = 1000  # samples; far beyond any sensor, it bounds the loop's delay line
MAX_SEED = 2**63 - 1


class Sensor(Protocol):
    """What every sensor kind provides: its registry key and a few words for reports."""

    @property
    def kind(self) -> str: ...

    @property
    def delay(self) -> int: ...

    def describe(self) -> str: ...

    def quantum(self, span: float) -> float | None:
        """One count in output units for an encoder over ``span``; None without one."""
        ...

    def noise_sigma(self) -> float | None:
        """σ of the additive noise in output units; None without noise."""
        ...


def _delay_words(delay: int) -> str:
    return f", {delay}-sample delay" if delay else ""


@dataclass(frozen=True)
class IdealSensor:
    """y = the true output (possibly delayed)."""

    delay: int = 0
    kind: ClassVar[str] = "ideal"

    def describe(self) -> str:
        return "ideal sensor" + _delay_words(self.delay)

    def quantum(self, span: float) -> float | None:
        return None

    def noise_sigma(self) -> float | None:
        return None


@dataclass(frozen=True)
class EncoderSensor:
    """The nearest of 2^bits counts over the kind's encoder span, zero ``offset`` counts off."""

    bits: int
    offset: Fraction = Fraction(0)  # counts, in [0, 1)
    sigma: Fraction | None = None  # noise on the angle before the encoder reads it
    seed: int = 0
    delay: int = 0
    kind: ClassVar[str] = "encoder"

    def describe(self) -> str:
        noise = f" with noise σ = {float(self.sigma):.3g}" if self.sigma else ""
        return f"{self.bits}-bit encoder{noise}{_delay_words(self.delay)}"

    def quantum(self, span: float) -> float | None:
        return span / float(2**self.bits)

    def noise_sigma(self) -> float | None:
        return float(self.sigma) if self.sigma else None


@dataclass(frozen=True)
class NoiseSensor:
    """y + σ·ν_k, ν_k standard normal from ``seed``."""

    sigma: Fraction
    seed: int = 0
    delay: int = 0
    kind: ClassVar[str] = "noise"

    def describe(self) -> str:
        return f"sensor with noise σ = {float(self.sigma):.3g}{_delay_words(self.delay)}"

    def quantum(self, span: float) -> float | None:
        return None

    def noise_sigma(self) -> float | None:
        return float(self.sigma)


IDEAL = IdealSensor()


def _optional_int(table: Table, key: str, maximum: int) -> int:
    return table.integer(key, minimum=0, maximum=maximum) if table.has(key) else 0


def _sigma(table: Table, required: bool) -> Fraction | None:
    sigma = table.number("sigma", required=required)
    if sigma is not None and sigma <= 0:
        raise SpecError(table.field("sigma"), "must be > 0 (leave it out for no noise)", format_fraction(sigma))
    return sigma


def _ideal(table: Table) -> Sensor:
    return IdealSensor(_optional_int(table, "delay", MAX_DELAY))


def _encoder(table: Table) -> Sensor:
    bits = table.integer("bits", minimum=2, maximum=40)
    offset = table.number("offset", Fraction(0))
    if not 0 <= offset < 1:
        raise SpecError(table.field("offset"), "must lie in [0, 1) counts", format_fraction(offset))
    return EncoderSensor(bits, offset, _sigma(table, required=False), _optional_int(table, "seed", MAX_SEED), _optional_int(table, "delay", MAX_DELAY))


def _noise(table: Table) -> Sensor:
    sigma = _sigma(table, required=True)
    assert sigma is not None
    return NoiseSensor(sigma, _optional_int(table, "seed", MAX_SEED), _optional_int(table, "delay", MAX_DELAY))


#: kind -> parser of the rest of the ``[rig.sensor]`` table
SENSOR_KINDS: dict[str, Callable[[Table], Sensor]] = {"ideal": _ideal, "encoder": _encoder, "noise": _noise}


def parse_sensor(table: Table | None) -> Sensor:
    """``{kind = "ideal" | "encoder" | "noise", ...}``; an absent table is the ideal sensor."""
    if table is None:
        return IDEAL
    kind = table.string("kind", "ideal", choices=tuple(SENSOR_KINDS))
    sensor = SENSOR_KINDS[kind](table)
    table.finish()
    return sensor
