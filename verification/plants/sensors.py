"""CasADi models of the rig's sensors, keyed like ``designer/rigs/sensors.py``'s SENSOR_KINDS.

A sensor model maps the plant's true output y (model units), the sample's standard
normal draw ν_k and its own parameters to the measurement: ``measure(y, nu, p) -> SX``.
Its parameters sit at the end of the plant's parameter vector, so one compiled plant
serves every value (``plants.plant_functions``); ν_k is a per-sample input of the loop
(as the load is), drawn here by :func:`noise_sequence` from the sensor's seed, so the
reference and the C loop read the same draws. ``delay`` is part of the structure: both
loops keep a line of the last ``delay`` measurements (``reference_loop``, ``cdriver``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from rftc.designer.rigs.sensors import EncoderSensor, NoiseSensor, Sensor


class SensorModel(Protocol):
    @property
    def n_params(self) -> int: ...

    @property
    def delay(self) -> int: ...

    def measure(self, y: ca.SX, nu: ca.SX, p: ca.SX) -> ca.SX: ...


@dataclass(frozen=True)
class IdealModel:
    """y, or y + σ·ν with ``noisy``. Params: [σ] when noisy."""

    noisy: bool = False
    delay: int = 0

    @property
    def n_params(self) -> int:
        return int(self.noisy)

    def measure(self, y: ca.SX, nu: ca.SX, p: ca.SX) -> ca.SX:
        return y + p[0] * nu if self.noisy else y


@dataclass(frozen=True)
class EncoderModel:
    """Δ·(⌊v/Δ + 1/2 + o⌋ − o), v = y (+ σ·ν when noisy): the nearest count, ties up, of an
    encoder whose zero is o counts off. Params: [Δ, o] (+ [σ] when noisy); with
    ``channels`` C > 1 (the arm: one encoder per joint) [Δ, o_0 … o_{C−1}] (+ [σ]), each
    channel's zero its own (a parameter, so one compiled plant serves every draw)."""

    noisy: bool = False
    delay: int = 0
    channels: int = 1

    @property
    def n_params(self) -> int:
        return 1 + self.channels + int(self.noisy)

    def measure(self, y: ca.SX, nu: ca.SX, p: ca.SX) -> ca.SX:
        quantum = p[0]
        offset = p[1] if self.channels == 1 else p[1 : 1 + self.channels]
        v = y + p[1 + self.channels] * nu if self.noisy else y
        return quantum * (ca.floor(v / quantum + 0.5 + offset) - offset)


Offsets = tuple[float, ...] | None


def _ideal(sensor: Sensor, span: float, channels: int, offsets: Offsets) -> tuple[SensorModel, tuple[float, ...]]:
    return IdealModel(False, sensor.delay), ()


def _encoder(sensor: Sensor, span: float, channels: int, offsets: Offsets) -> tuple[SensorModel, tuple[float, ...]]:
    assert isinstance(sensor, EncoderSensor)
    sigma = sensor.noise_sigma()
    zeros = (float(sensor.offset),) * channels if offsets is None else tuple(map(float, offsets))
    params = (span / 2**sensor.bits, *zeros, *((sigma,) if sigma else ()))
    return EncoderModel(sigma is not None, sensor.delay, channels), params


def _noise(sensor: Sensor, span: float, channels: int, offsets: Offsets) -> tuple[SensorModel, tuple[float, ...]]:
    assert isinstance(sensor, NoiseSensor)
    return IdealModel(True, sensor.delay), (float(sensor.sigma),)


#: kind -> (sensor spec, encoder span of the plant kind, channels, per-channel encoder
#: offsets or None) -> (model, its parameter values)
SENSOR_MODELS: dict[str, Callable[[Sensor, float, int, Offsets], tuple[SensorModel, tuple[float, ...]]]] = {
    "ideal": _ideal,
    "encoder": _encoder,
    "noise": _noise,
}


def sensor_model(sensor: Sensor, span: float, channels: int = 1, offsets: Offsets = None) -> tuple[SensorModel, tuple[float, ...]]:
    """The CasADi model of the spec's sensor and its parameter values.

    ``channels`` outputs read through it (the arm's joints); an encoder's zero offset per
    channel is ``offsets`` (counts, one per channel) when given, else the spec's for all.
    """
    if offsets is not None and (sensor.kind != "encoder" or len(offsets) != channels):
        raise ValueError(f"offsets: {channels} per-channel encoder offsets, for an encoder only")
    return SENSOR_MODELS[sensor.kind](sensor, span, channels, offsets)


def noise_sequence(sensor: Sensor, samples: int, channels: int = 1) -> np.ndarray:
    """ν_0..ν_{K−1}: standard normal draws of ``default_rng(seed)`` for a noisy sensor, zeros otherwise.

    Shape (K,) for one channel; (K, channels) for several (the arm: one sensor per joint),
    drawn row after row, so channel 0 of a J-channel sequence is not the 1-channel one.
    """
    shape = samples if channels == 1 else (samples, channels)
    if sensor.noise_sigma() is None:
        return np.zeros(shape)
    return np.random.default_rng(getattr(sensor, "seed", 0)).standard_normal(shape)
