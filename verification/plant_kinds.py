"""The plant-kind registry: ``[rig] kind`` -> the CasADi model and the words reports use.

Keyed like ``designer/rig.py``'s RIG_KINDS (a test fails when the two sets differ). A new
kind is a ``plant_<kind>.py`` module with its model and its :class:`PlantKind` entry, and
one line here.
"""

from __future__ import annotations

from rftc.designer.errors import SpecError
from rftc.designer.spec import Spec
from rftc.verification.plant_arm import ARM
from rftc.verification.plant_chain import CHAIN
from rftc.verification.plant_manipulator import MANIPULATOR
from rftc.verification.plants import Plant, PlantKind

PLANT_KINDS: dict[str, PlantKind] = {"manipulator": MANIPULATOR, "chain": CHAIN, "arm": ARM}
#: a run shorter than this many samples has no steady state to measure a band over
MIN_SAMPLES = 100


def plant_kind(spec: Spec) -> PlantKind:
    """The kind of the spec's rig after the rules of every kind and its own, or a SpecError."""
    if spec.rig is None:  # only a Spec built by hand: parse_spec gives every spec a rig
        raise SpecError("rig", "is required to run the experiments (DESIGN.md §4); add a [rig] section")
    if spec.rig.duration < MIN_SAMPLES * spec.ts:
        rule = f"must be at least {MIN_SAMPLES} sampling periods ({float(MIN_SAMPLES * spec.ts):g} s)"
        raise SpecError("rig.duration", rule, f"{float(spec.rig.duration):g}")
    kind = PLANT_KINDS[spec.rig.kind]
    kind.check(spec)
    return kind


def rig_plant(spec: Spec, substeps: int) -> Plant:
    """The spec's rig as a plant with its true parameters."""
    return plant_kind(spec).build(spec, substeps)
