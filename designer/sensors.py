"""The sensor of a rig (``[rig.sensor]``): a registry of kinds, each parsing its own keys.

A sensor maps the plant's true output to the reading the controller gets. The CasADi
model of each kind is in ``verification/sensors.py``, keyed by the same names (a test
fails when the two sets differ). A new kind (noise, an offset, a delay, ...) is one
dataclass and one parser here and one model there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

from rftc.designer.table import Table


class Sensor(Protocol):
    """What every sensor kind provides: its registry key and a few words for reports."""

    @property
    def kind(self) -> str: ...

    def describe(self) -> str: ...


@dataclass(frozen=True)
class IdealSensor:
    """y = the true output."""

    kind: ClassVar[str] = "ideal"

    def describe(self) -> str:
        return "ideal sensor"


@dataclass(frozen=True)
class EncoderSensor:
    """The nearest of 2^bits counts over the kind's encoder span (one revolution for an angle)."""

    bits: int
    kind: ClassVar[str] = "encoder"

    def describe(self) -> str:
        return f"{self.bits}-bit encoder"


IDEAL = IdealSensor()


def _encoder(table: Table) -> Sensor:
    return EncoderSensor(table.integer("bits", minimum=2, maximum=40))


#: kind -> parser of the rest of the ``[rig.sensor]`` table
SENSOR_KINDS: dict[str, Callable[[Table], Sensor]] = {"ideal": lambda _table: IDEAL, "encoder": _encoder}


def parse_sensor(table: Table | None) -> Sensor:
    """``{kind = "ideal" | "encoder", ...}``; an absent table is the ideal sensor."""
    if table is None:
        return IDEAL
    kind = table.string("kind", "ideal", choices=tuple(SENSOR_KINDS))
    sensor = SENSOR_KINDS[kind](table)
    table.finish()
    return sensor
