"""What a sweep runs: ``--vary``/``--set`` parsed into design points, each a spec.

A KEY is a dotted path into the spec's TOML (``observer.iota``, ``rig.sensor.bits``,
``observer.poles.bandwidth``, ``sampling.period``), several keys joined by ``+`` move
together (``observer.poles.bandwidth+observer.poles.kappa=60,90,120``), or one of the
run keys ``variant`` (design | baseline | linear_observer) and ``gain_factor`` (f, the
controller and observer built with f·M0, paper experiment 3). VALUES is a list
(``12,14,16``, ``"-2/15,-2/25"``), a grid ``lin:A:B:N`` or ``log:A:B:N``, or a random
draw ``uniform:A:B``, ``loguniform:A:B``, ``int:A:B`` (with ``--samples S``). Values are
put into the TOML as the user wrote them and the spec parser checks every point before
anything runs, so a bad value is one line naming the spec field.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction, parse_number
from rftc.designer.rigs.registry import NO_RIG_KIND
from rftc.designer.spec.model import Spec, parse_spec

VARIANTS = ("design", "baseline", "linear_observer", "peer")  # peer: the spec's [comparison], else its baseline
RUN_KEYS = ("variant", "gain_factor")
GRID_KINDS = ("lin", "log")
RANDOM_KINDS = ("uniform", "loguniform", "int")
_KEY = re.compile(r"[a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)*")
_INT = re.compile(r"[+-]?[0-9]+")  # ASCII: int() would also read "١٢" and full-width digits
MAX_POINTS = 100_000  # far beyond a useful sweep; bounds the work of a typo


@dataclass(frozen=True)
class Axis:
    """One ``--vary``: keys moving together, and either grid values or a random law."""

    keys: tuple[str, ...]
    values: tuple[object, ...] = ()  # grid values; empty for a random axis
    law: str = ""  # "uniform" | "loguniform" | "int" for a random axis
    low: Fraction = Fraction(0)
    high: Fraction = Fraction(0)

    @property
    def random(self) -> bool:
        return bool(self.law)

    @property
    def name(self) -> str:
        return "+".join(self.keys)


def _scalar(text: str) -> object:
    """A value as TOML would hold it: an integer, a boolean, or a string for the spec parser."""
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]  # quoted as in TOML (--vary 'observer.iota="-2/15"'): the string inside, as written
    if _INT.fullmatch(text):
        return int(text)
    if text in ("true", "false"):
        return text == "true"
    return text


def _exact_text(value: Fraction) -> object:
    return int(value) if value.denominator == 1 else format_fraction(value)


def _grid(kind: str, args: list[str], where: str) -> tuple[object, ...]:
    if len(args) != 3:
        raise SpecError(where, f"{kind}: takes A:B:N", ":".join(args))
    low, high = parse_number(args[0], where), parse_number(args[1], where)
    if not _INT.fullmatch(args[2]) or not 2 <= int(args[2]) <= 10_000:
        raise SpecError(where, f"{kind}: N must be an integer in 2..10000", args[2])
    count = int(args[2])
    if kind == "lin":
        return tuple(_exact_text(low + (high - low) * i / (count - 1)) for i in range(count))
    if low <= 0 or high <= 0:
        raise SpecError(where, "log: A and B must be > 0", ":".join(args))
    ratio = math.log(float(high) / float(low))
    return tuple(f"{float(low) * math.exp(ratio * i / (count - 1)):.12g}" for i in range(count))


def parse_vary(text: str, option: str = "--vary") -> Axis:
    """``KEY[+KEY...]=VALUES`` (module docstring) into an :class:`Axis`."""
    if "=" not in text:
        raise SpecError(option, "must be KEY=VALUES", text)
    lhs, rhs = text.split("=", 1)
    keys = tuple(k.strip() for k in lhs.split("+"))
    for key in keys:
        if not _KEY.fullmatch(key):
            raise SpecError(option, "KEY must be a dotted spec path such as observer.iota, or variant, gain_factor", key)
    if len(set(keys)) != len(keys):
        raise SpecError(option, "names a key twice", lhs)
    head, _, rest = rhs.partition(":")
    if rest and head in GRID_KINDS:
        values = _grid(head, rest.split(":"), option)
    elif rest and head in RANDOM_KINDS:
        bounds = rest.split(":")
        if len(bounds) != 2:
            raise SpecError(option, f"{head}: takes A:B", rest)
        low, high = parse_number(bounds[0], option), parse_number(bounds[1], option)
        if not low < high or (head == "loguniform" and low <= 0) or (head == "int" and (low.denominator != 1 or high.denominator != 1)):
            raise SpecError(option, f"{head}: needs A < B" + (" > 0" if head == "loguniform" else ", integers" if head == "int" else ""), rest)
        return Axis(keys, law=head, low=low, high=high)
    else:
        values = tuple(_scalar(v) for v in rhs.split(","))
        if any(v == "" for v in values):
            raise SpecError(option, "VALUES must not be empty", text)
    return Axis(keys, values=values)


def parse_set(text: str) -> tuple[str, object]:
    """``--set KEY=VALUE``: one fixed override of every point."""
    axis = parse_vary(text, "--set")
    if axis.random or len(axis.values) != 1 or len(axis.keys) != 1:
        raise SpecError("--set", "must be KEY=VALUE (one key, one value)", text)
    return axis.keys[0], axis.values[0]


def _draw(axis: Axis, rng: np.random.Generator) -> object:
    lo, hi = float(axis.low), float(axis.high)
    if axis.law == "int":
        return int(rng.integers(int(axis.low), int(axis.high) + 1))
    if axis.law == "uniform":
        return f"{rng.uniform(lo, hi):.12g}"
    return f"{math.exp(rng.uniform(math.log(lo), math.log(hi))):.12g}"


def point_overrides(axes: list[Axis], samples: int, seed: int) -> list[dict[str, object]]:
    """Every point's {key: value}: the grid product, times ``samples`` random draws.

    The draws come from ``seed`` alone, so a resumed sweep sees the same points.
    """
    grid_axes = [a for a in axes if not a.random]
    random_axes = [a for a in axes if a.random]
    if random_axes and samples < 1:
        raise SpecError("--samples", "must be >= 1 when a --vary draws at random (uniform:, loguniform:, int:)", samples)
    if samples and not random_axes:
        raise SpecError("--samples", "needs a random --vary (uniform:A:B, loguniform:A:B or int:A:B)", samples)
    total = math.prod(len(a.values) for a in grid_axes) * max(samples, 1)
    if total > MAX_POINTS:
        raise SpecError("--vary", f"the sweep would have {total} design points; at most {MAX_POINTS}")
    rng = np.random.default_rng(seed)
    draws = [[{k: _draw(a, rng) for a in random_axes for k in a.keys} for _ in range(samples)]] if random_axes else [[{}]]
    points = []
    for combo in itertools.product(*(a.values for a in grid_axes)):
        fixed = {k: v for a, v in zip(grid_axes, combo) for k in a.keys}
        points += [{**fixed, **d} for d in draws[0]]
    return points


def put(data: dict[str, Any], key: str, value: object) -> None:
    """Set the dotted ``key`` in the TOML data, creating missing tables; SpecError if a part is not a table."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise SpecError(key, f"cannot be set: {'.'.join(parts[: i + 1])} is not a table in the spec (it is {nxt!r})")
        node = nxt
    node[parts[-1]] = value


def linear_observer(spec: Spec) -> Spec:
    """The linear observer (ι = 0, the GPIO) with the spec's finite-time law and poles."""
    name = spec.name if spec.name.endswith("_lo") else f"{spec.name[:37]}_lo"
    return dataclasses.replace(spec, name=name, observer=dataclasses.replace(spec.observer, iota=Fraction(0)))


@dataclass(frozen=True)
class PointSpec:
    """A design point: its overrides, the spec they make, and the run keys."""

    index: int
    overrides: dict[str, object]
    spec: Spec
    gain_factor: Fraction
    fixed_sensor: frozenset[str] = frozenset()  # sensor fields the overrides set: realisations do not draw them


def build_point(index: int, base: dict[str, Any], overrides: dict[str, object]) -> PointSpec:
    """Apply ``overrides`` to a copy of the TOML data and parse it (SpecError on a bad value)."""
    data = copy.deepcopy(base)
    if "rig" not in data and any(k == "rig" or k.startswith("rig.") for k in overrides):
        data["rig"] = {"kind": NO_RIG_KIND}  # a spec without [rig] is on this kind: setting a key inside must not change it
    for key, value in overrides.items():
        if key not in RUN_KEYS:
            put(data, key, value)
    digest = hashlib.sha256(json.dumps([base, overrides], sort_keys=True, default=str).encode()).hexdigest()
    spec = parse_spec(data, digest)
    variant = overrides.get("variant", "design")
    if variant not in VARIANTS:
        raise SpecError("variant", f"must be one of {', '.join(VARIANTS)}", variant)
    if variant == "baseline":
        spec = spec.linear_baseline()
    elif variant == "peer":
        spec = spec.comparison_peer()
    elif variant == "linear_observer":
        spec = linear_observer(spec)
    f = parse_number(overrides.get("gain_factor", 1), "gain_factor")
    if f <= 0:
        raise SpecError("gain_factor", "must be > 0", overrides["gain_factor"])
    fixed = {k.split(".")[-1] for k in overrides if k.startswith("rig.sensor.")}
    table = overrides.get("rig.sensor")
    if isinstance(table, dict):
        fixed |= set(table)
    return PointSpec(index, dict(overrides), spec, f, frozenset(fixed))
