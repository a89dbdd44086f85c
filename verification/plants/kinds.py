"""The plant-kind registry: ``[rig] kind`` -> the CasADi model and the words reports use.

Keyed like ``designer/rigs/registry.py``'s RIG_KINDS (a test fails when the two sets differ). A new
kind is a ``plants/<kind>.py`` module with its model and its :class:`PlantKind` entry, and
one line here.
"""

from __future__ import annotations

from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.spec.model import Spec
from rftc.verification.plants.arm import ARM
from rftc.verification.plants.chain import CHAIN
from rftc.verification.plants.manipulator import MANIPULATOR
from rftc.verification.plants.model import Plant, PlantKind, check_nyquist

PLANT_KINDS: dict[str, PlantKind] = {"manipulator": MANIPULATOR, "chain": CHAIN, "arm": ARM}
#: a run shorter than this many samples has no steady state to measure a band over
MIN_SAMPLES = 100
#: a run longer than this many samples is refused before its arrays are allocated (8 bytes ×
#: states × samples each: 10^7 samples of the example's 5 states are 400 MB per signal)
MAX_SAMPLES = 10_000_000


def check_duration(duration: Fraction, ts: Fraction, field: str = "rig.duration") -> None:
    """A run of ``duration`` at ``ts`` has MIN_SAMPLES to MAX_SAMPLES samples, or a SpecError naming ``field``."""
    if duration < MIN_SAMPLES * ts:
        raise SpecError(field, f"must be at least {MIN_SAMPLES} sampling periods ({float(MIN_SAMPLES * ts):g} s)", f"{float(duration):g}")
    if duration > MAX_SAMPLES * ts:
        raise SpecError(field, f"must be at most {MAX_SAMPLES} sampling periods ({float(MAX_SAMPLES * ts):g} s)", f"{float(duration):g}")


def plant_kind(spec: Spec) -> PlantKind:
    """The kind of the spec's rig after the rules of every kind and its own, or a SpecError."""
    if spec.rig is None:  # only a Spec built by hand: parse_spec gives every spec a rig
        raise SpecError("rig", "is required to run the experiments (DESIGN.md §4); add a [rig] section")
    check_duration(spec.rig.duration, spec.ts)
    check_nyquist(spec.rig.reference.frequency, spec.ts, "rig.joints[0].reference.frequency" if spec.rig.kind == "arm" else "rig.reference.frequency")
    kind = PLANT_KINDS[spec.rig.kind]
    kind.check(spec)
    return kind


def rig_plant(spec: Spec, substeps: int) -> Plant:
    """The spec's rig as a plant with its true parameters."""
    return plant_kind(spec).build(spec, substeps)
