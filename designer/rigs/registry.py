"""The ``[rig]`` section: the simulated plant verification runs, one registry entry per kind.

``[rig] kind`` picks the entry (default ``"manipulator"``, the paper's rig, so a spec
written before kinds existed reads as before); the entry parses and validates the rest
of the section. A spec with no ``[rig]`` at all is verified and built on the generic
plant with every default of its kind (``NO_RIG_KIND``): the chain of any order. The CasADi model of each kind is in ``verification/plants/kinds.py``,
keyed by the same names (a test fails when the two sets differ). A new kind is one
module (its dataclass and parser) and one line in ``RIG_KINDS``.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Protocol

from rftc.designer.rigs.arm import parse_arm
from rftc.designer.rigs.chain import parse_chain
from rftc.designer.rigs.fields import Load, Reference
from rftc.designer.rigs.manipulator import parse_manipulator
from rftc.designer.rigs.sensors import Sensor
from rftc.designer.table import Table


class Rig(Protocol):
    """What every rig kind provides (the rest of its fields are the kind's own)."""

    @property
    def kind(self) -> str: ...

    @property
    def reference(self) -> Reference: ...

    @property
    def duration(self) -> Fraction: ...

    @property
    def load(self) -> Load | None: ...

    @property
    def sensor(self) -> Sensor: ...

    @property
    def channels(self) -> int:
        """Inputs = outputs: 1, or J for the arm (whose single-channel view above is joint 0's)."""
        ...

    @property
    def encoder_span(self) -> float:
        """What an encoder's 2^bits counts cover, in output units."""
        ...


#: kind -> parser of the ``[rig]`` table, given the spec's n and m
RIG_KINDS: dict[str, Callable[[Table, int, int], Rig]] = {"manipulator": parse_manipulator, "chain": parse_chain, "arm": parse_arm}
DEFAULT_KIND = "manipulator"
#: the kind of a spec without a ``[rig]`` section, every key at its default
NO_RIG_KIND = "chain"


def parse_rig(table: Table | None, n: int, m: int) -> Rig:
    """The rig of ``kind`` (default manipulator), validated by its own entry; without a
    ``[rig]`` table, the ``NO_RIG_KIND`` rig with its defaults."""
    if table is None:
        return RIG_KINDS[NO_RIG_KIND](Table({}, "rig"), n, m)
    kind = table.string("kind", DEFAULT_KIND, choices=tuple(RIG_KINDS))
    return RIG_KINDS[kind](table, n, m)
