"""``[rig] kind = "chain"``: the generic plant x^(n) = ψ_true·u + ξ(t) of eq. (8).

ξ(t) = Σ_i a_i·t^i + Σ_j A_j·sin(2π f_j t + φ_j): the polynomial part is what the observer
models (degree ≤ m − 1 by default), the sinusoids a part it does not. ψ_true =
input_gain_ratio·ψ0, so the controller's ψ0 is off the plant's by that ratio. Only parsed
here; the CasADi model is ``verification/plants/chain.py``. Every key has a default
(README, "The spec"), so ``[rig] kind = "chain"`` alone is a complete rig. The load is
a step added to x^(n) (a step in ξ) on [start, stop): experiment 2's "step in the
disturbance"; by default of size 1 on [5/8, 7/8) of the duration.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

from rftc.designer.errors import SpecError
from rftc.designer.numbers import parse_number
from rftc.designer.rigs.fields import Load, Reference, Sinusoid, load, positive, reference, sinusoids
from rftc.designer.rigs.sensors import Sensor, parse_sensor
from rftc.designer.table import Table

#: ξ's polynomial when none is given: its first m coefficients (degree ≤ m − 1, Assumption 1)
DEFAULT_POLYNOMIAL = (Fraction(1), Fraction(-4, 5), Fraction(3, 10))
#: ψ_true / ψ0: the inverse of the manipulator's inertia ratio 0.8, the same model error
DEFAULT_INPUT_GAIN_RATIO = Fraction(5, 4)
DEFAULT_REFERENCE = Reference(Fraction(1, 2), Fraction(1))
DEFAULT_DURATION = Fraction(4)
DEFAULT_LOAD_VALUE = Fraction(1)
#: the default load is on over [5/8, 7/8) of the duration: inside the error-band window
#: [duration/2, duration] or [2 s, duration], with time to recover before the end
DEFAULT_LOAD_SPAN = (Fraction(5, 8), Fraction(7, 8))
MAX_COEFFICIENTS = 32


@dataclass(frozen=True)
class ChainRig:
    """The chain's true input gain ratio, its disturbance, reference, horizon and sensor."""

    input_gain_ratio: Fraction  # ψ_true / ψ0
    polynomial: tuple[Fraction, ...]  # a_0, a_1, ...: ξ's polynomial part
    disturbance: tuple[Sinusoid, ...]  # ξ's sinusoids
    reference: Reference
    duration: Fraction
    sensor: Sensor
    load: Load | None  # None when the spec sets value = 0
    kind: ClassVar[str] = "chain"
    channels: ClassVar[int] = 1
    encoder_span: ClassVar[float] = 1.0  # an encoder on the chain counts 2^bits per unit of output


def _polynomial(table: Table, m: int) -> tuple[Fraction, ...]:
    raw = table.array("polynomial", required=False)
    if raw is None:
        return DEFAULT_POLYNOMIAL[:m]
    if len(raw) > MAX_COEFFICIENTS:
        raise SpecError(table.field("polynomial"), f"must list at most {MAX_COEFFICIENTS} coefficients", len(raw))
    return tuple(parse_number(v, f"{table.field('polynomial')}[{i}]") for i, v in enumerate(raw))


def parse_chain(table: Table, n: int, m: int) -> ChainRig:
    """The chain's ``[rig]`` keys; every one optional (module docstring)."""
    ratio = table.number("input_gain_ratio", DEFAULT_INPUT_GAIN_RATIO)
    if ratio == 0:
        raise SpecError(table.field("input_gain_ratio"), "must not be zero", "0")
    dist = table.table("disturbance", required=False)
    poly: tuple[Fraction, ...] = DEFAULT_POLYNOMIAL[:m]
    waves: tuple[Sinusoid, ...] = ()
    if dist is not None:
        poly = _polynomial(dist, m)
        waves = sinusoids(dist.array("sinusoids", required=False), dist.field("sinusoids"))
        dist.finish()
    duration = positive(table, "duration", default=DEFAULT_DURATION)
    step = load(table.table("load", required=False), "value")
    if step is None:
        step = Load(DEFAULT_LOAD_VALUE, DEFAULT_LOAD_SPAN[0] * duration, DEFAULT_LOAD_SPAN[1] * duration)
    rig = ChainRig(
        input_gain_ratio=ratio,
        polynomial=poly,
        disturbance=waves,
        reference=reference(table.table("reference", required=False), "amplitude", DEFAULT_REFERENCE),
        duration=duration,
        sensor=parse_sensor(table.table("sensor", required=False)),
        load=step if step.value != 0 else None,
    )
    table.finish()
    return rig
