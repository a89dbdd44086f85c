"""CasADi models of the rig's sensors, keyed like ``designer/sensors.py``'s SENSOR_KINDS.

A sensor model maps the plant's true output y (model units) and its own parameters to
the reading: ``measure(y, p) -> SX``. Its parameters sit at the end of the plant's
parameter vector, so one compiled plant serves every value (``plants.plant_functions``).
A stateful or random sensor (a delay, noise) would need a per-sample input of the loop
(as the load is); that is for the entry that adds it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import casadi as ca

from rftc.designer.sensors import EncoderSensor, Sensor


class SensorModel(Protocol):
    n_params: int

    def measure(self, y: ca.SX, p: ca.SX) -> ca.SX: ...


@dataclass(frozen=True)
class IdealModel:
    n_params: ClassVar[int] = 0

    def measure(self, y: ca.SX, p: ca.SX) -> ca.SX:
        return y


@dataclass(frozen=True)
class EncoderModel:
    """Δ·floor(y/Δ + 1/2), Δ = span/2^bits: the nearest count, ties toward +∞. Params: [Δ]."""

    n_params: ClassVar[int] = 1

    def measure(self, y: ca.SX, p: ca.SX) -> ca.SX:
        quantum = p[0]
        return quantum * ca.floor(y / quantum + 0.5)


def _encoder(sensor: Sensor, span: float) -> tuple[SensorModel, tuple[float, ...]]:
    assert isinstance(sensor, EncoderSensor)
    return EncoderModel(), (span / 2**sensor.bits,)


#: kind -> (sensor spec, encoder span of the plant kind) -> (model, its parameter values)
SENSOR_MODELS: dict[str, Callable[[Sensor, float], tuple[SensorModel, tuple[float, ...]]]] = {
    "ideal": lambda _sensor, _span: (IdealModel(), ()),
    "encoder": _encoder,
}


def sensor_model(sensor: Sensor, span: float) -> tuple[SensorModel, tuple[float, ...]]:
    """The CasADi model of the spec's sensor and its parameter values."""
    return SENSOR_MODELS[sensor.kind](sensor, span)
