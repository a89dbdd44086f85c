"""The design spec: a TOML file parsed strictly into a frozen, validated :class:`Spec`.

A Spec that exists satisfies every rule of the paper that can be checked before the
derivation (counts, stability and pairing of stated poles, ranges of ρ and ι); the
Hurwitz certificate of the resulting polynomials is computed in ``design``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction, parse_number, parse_pole
from rftc.designer.polynomials import Characteristic, validate_poles
from rftc.designer.powers import iota_conditions, require, rho_conditions
from rftc.designer.rigs.registry import Rig, parse_rig
from rftc.designer.schemes import SCHEMES as SCHEME_REGISTRY
from rftc.designer.spec.names import BASELINE_SUFFIX, check_name
from rftc.designer.spec.text import parse_toml, read_spec_text
from rftc.designer.table import Table
from rftc.designer.tunable import check_scheme, check_tunable

MAX_ORDER = 32  # N = n + m; far beyond practice, it bounds the work of a malformed spec
SCALARS = ("double", "float")
#: how the generated C raises to a fractional power: libm pow, or exp2(a·log2 x) (c99_print)
POWS = ("libm", "exp2log2")
SCHEMES = tuple(SCHEME_REGISTRY)  # the registry decides; the CLI's --scheme choices are these too


@dataclass(frozen=True)
class ControllerSpec:
    rho: Fraction
    poles: Characteristic
    u_min: Fraction | None = None
    u_max: Fraction | None = None


#: Consecutive samples ``observer.innovation_limit`` rejects, by default, before the
#: observer restarts from y: a burst of outliers is ridden through, a real jump of y
#: (a step, a re-homed sensor) is followed 10 samples late.
MAX_REJECTS = 10


@dataclass(frozen=True)
class ObserverSpec:
    iota: Fraction
    poles: Characteristic
    relax_parity: bool = False
    #: |y − x̂_0| beyond this (the output's unit) rejects y; None: every finite y is taken
    innovation_limit: Fraction | None = None
    max_rejects: int = MAX_REJECTS


@dataclass(frozen=True)
class CodegenSpec:
    scalar: str = "double"
    scheme: str = "euler"
    pow: str = "libm"
    #: parameters of bandwidth-form families the C may change at run time (rftc.designer.tunable)
    tunable: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        # dataclasses.replace runs this too, so an override (rftc generate --scheme, the
        # API's certified_design(scheme=...)) is held to the same rule as the TOML
        for key, value, choices in (("scalar", self.scalar, SCALARS), ("scheme", self.scheme, SCHEMES), ("pow", self.pow, POWS)):
            if value not in choices:
                raise SpecError(f"codegen.{key}", f"must be one of {', '.join(choices)}", value)
        check_scheme(self.tunable, self.scheme)


#: ``comparison.kind``: what the reports compare the design against. Only rftc tune's
#: linear design tuned for the spec's sensor is stated; without [comparison] the reports
#: compare against the paper-gains baseline (:meth:`Spec.linear_baseline`) and say so.
COMPARISON_KINDS = ("tuned-linear",)


@dataclass(frozen=True)
class ComparisonSpec:
    """``[comparison]``: the linear design (ι = 0, ρ = 1) the reports compare against, with its
    own disturbance order and polynomials (``rftc tune`` writes it, tuned for the same sensor)."""

    kind: str
    m: int
    controller: Characteristic
    observer: Characteristic


@dataclass(frozen=True)
class Spec:
    """A validated design statement. ``N`` = n + m is the observer's order."""

    name: str
    n: int
    m: int
    psi0: Fraction
    controller: ControllerSpec
    observer: ObserverSpec
    ts: Fraction
    codegen: CodegenSpec
    rig: Rig | None
    source_sha256: str
    comparison: ComparisonSpec | None = None

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name
        return self.n + self.m

    def linear_baseline(self) -> Spec:
        """The same poles with ι = 0 and ρ = 1: the GPIO observer and GPI law (eq. 21)."""
        return dataclasses.replace(
            self,
            name=self.name if self.name.endswith(BASELINE_SUFFIX) else f"{self.name}{BASELINE_SUFFIX}",
            controller=dataclasses.replace(self.controller, rho=Fraction(1)),
            observer=dataclasses.replace(self.observer, iota=Fraction(0)),
        )

    def comparison_peer(self) -> Spec:
        """What the reports compare the design against: ``[comparison]``'s tuned linear design
        when the spec states one, else the paper-gains baseline (:meth:`linear_baseline`)."""
        peer = self.comparison
        if peer is None:
            return self.linear_baseline()
        return dataclasses.replace(
            self,
            name=self.name if self.name.endswith(BASELINE_SUFFIX) else f"{self.name}{BASELINE_SUFFIX}",
            m=peer.m,
            controller=dataclasses.replace(self.controller, rho=Fraction(1), poles=peer.controller),
            observer=dataclasses.replace(self.observer, iota=Fraction(0), poles=peer.observer),
            comparison=None,
        )


def _characteristic(table: Table, degree: int, *, constant_first: bool = False) -> Characteristic:
    """``constant_first``: the spec lists the gains from the constant term up (the controller's
    c_1..c_n, as rftc prints them); Characteristic holds them highest power first."""
    if table.has("poles") == table.has("gains"):
        raise SpecError(table.field("poles"), "give exactly one of poles (list or bandwidth table) and gains")
    if table.has("gains"):
        raw = table.array("gains") or []
        if len(raw) != degree:
            raise SpecError(table.field("gains"), f"must list exactly {degree} gains", len(raw))
        gains = tuple(parse_number(v, f"{table.field('gains')}[{i}]") for i, v in enumerate(raw))
        return Characteristic(degree, gains=tuple(reversed(gains)) if constant_first else gains)
    raw_poles = table.raw("poles")
    field = table.field("poles")
    if isinstance(raw_poles, dict):
        band = Table(raw_poles, field)
        omega = band.number("bandwidth")
        zeta = band.number("damping", Fraction(1))
        kappa = band.number("kappa", omega)
        band.finish()
        for key, value in (("bandwidth", omega), ("damping", zeta), ("kappa", kappa)):
            if value is None or value <= 0:
                raise SpecError(band.field(key), "must be > 0 for a stable polynomial", format_fraction(value or Fraction(0)))
        return Characteristic(degree, bandwidth=omega, damping=zeta, kappa=kappa, kappa_stated=band.has("kappa"))
    if not isinstance(raw_poles, list):
        raise SpecError(field, "must be a list of poles or a table {bandwidth, damping, kappa}", raw_poles)
    poles = tuple(parse_pole(v, f"{field}[{i}]") for i, v in enumerate(raw_poles))
    validate_poles(poles, degree, field)
    return Characteristic(degree, poles=poles)


def _saturation(table: Table) -> tuple[Fraction | None, Fraction | None]:
    u_min = table.number("u_min", required=False)
    u_max = table.number("u_max", required=False)
    if u_min is not None and u_max is not None and not u_min < u_max:
        raise SpecError(table.field("u_max"), "must be greater than controller.u_min", format_fraction(u_max))
    return u_min, u_max


def _innovation(table: Table, derive: bool) -> tuple[Fraction | None, int, bool]:
    """``observer.innovation_limit`` (> 0, or ``false`` for none) and ``observer.max_rejects``
    (needs a limit); the last item is True when the key is absent and ``derive``: the caller
    then puts :func:`default_innovation_limit` in its place."""
    raw = table.raw("innovation_limit", required=False)
    limit: Fraction | None = None
    if raw is True:
        raise SpecError(table.field("innovation_limit"), "must be a number > 0 (in the output's unit) or false (no limit)", raw)
    if raw is not None and raw is not False:
        limit = table.number("innovation_limit")
        if limit <= 0:
            raise SpecError(table.field("innovation_limit"), "must be > 0 (in the output's unit) or false (no limit)", format_fraction(limit))
    derived = raw is None and derive
    if not table.has("max_rejects"):
        return limit, MAX_REJECTS, derived
    if limit is None and not derived:
        raise SpecError(table.field("max_rejects"), "needs an observer.innovation_limit (it counts the samples the limit rejects)", table.raw("max_rejects"))
    return limit, table.integer("max_rejects", minimum=1, maximum=1_000_000), derived


def default_innovation_limit(rig: Rig) -> Fraction:
    """The limit a spec without ``observer.innovation_limit`` gets: one span of the rig's
    sensor (``encoder_span``: a revolution, 2π rad, for an angle; 1 for the chain), to 4
    digits. A y that differs from the observer's one-sample prediction by more than the
    whole span its sensor covers is no measurement (issue 27: one y = 1e15 taken by the
    finite-time observer ran the loop off to 1e12 rad with fault 0); clean runs stay below
    it by orders of magnitude, and verify fails a limit the clean run reaches."""
    return Fraction(format(rig.encoder_span, ".4g"))


def parse_spec(data: dict[str, Any], source_sha256: str = "", *, derive_innovation_limit: bool = True) -> Spec:
    """Validate a parsed TOML document; raise SpecError on the first broken rule.

    ``derive_innovation_limit``: a spec without ``observer.innovation_limit`` gets
    :func:`default_innovation_limit` (False: no limit; ``parse_joints_spec`` puts the
    arm rig's default in afterwards, a joint's document having no ``[rig]``)."""
    top = Table(data, "")
    name = check_name(top.raw("name"))
    plant = top.table("plant")
    if plant.has("joints"):
        # parse_joints_spec takes these; a command that reached here takes one joint only
        raise SpecError("plant.joints", "a multi-joint spec: this command takes single-joint specs (rftc design, generate, verify, build and report take both)")
    n = plant.integer("order", minimum=1, maximum=MAX_ORDER)
    psi0 = plant.number("input_gain")
    if psi0 == 0:
        raise SpecError("plant.input_gain", "must not be zero", "0")
    plant.finish()
    dist = top.table("disturbance")
    m = dist.integer("order", minimum=1, maximum=MAX_ORDER)
    if n + m > MAX_ORDER:
        raise SpecError("disturbance.order", f"plant.order + disturbance.order must be at most {MAX_ORDER}", n + m)
    dist.finish()
    ctrl = top.table("controller")
    rho = ctrl.number("rho")
    require(rho_conditions(rho))
    ctrl_poles = _characteristic(ctrl, n, constant_first=True)
    u_min, u_max = _saturation(ctrl)
    ctrl.finish()
    obs = top.table("observer")
    iota = obs.number("iota")
    relax = obs.boolean("relax_parity", False)
    require(iota_conditions(iota, n + m, relax))
    obs_poles = _characteristic(obs, n + m)
    limit, max_rejects, derived = _innovation(obs, derive_innovation_limit)
    obs.finish()
    sampling = top.table("sampling")
    ts = sampling.number("period")
    if ts <= 0:
        raise SpecError("sampling.period", "must be > 0", format_fraction(ts))
    sampling.finish()
    gen = top.table("codegen", required=False)
    codegen = CodegenSpec()
    if gen is not None:
        scheme = gen.string("scheme", "euler", choices=SCHEMES)
        tunable = check_tunable(gen.raw("tunable", []), ctrl_poles, obs_poles, scheme)
        codegen = CodegenSpec(gen.string("scalar", "double", choices=SCALARS), scheme, gen.string("pow", "libm", choices=POWS), tunable)
        gen.finish()
    rig = parse_rig(top.table("rig", required=False), n, m)
    if derived:
        limit = default_innovation_limit(rig)
    comparison = _comparison(top.table("comparison", required=False), n)
    top.finish()
    return Spec(
        name=name,
        n=n,
        m=m,
        psi0=psi0,
        controller=ControllerSpec(rho, ctrl_poles, u_min, u_max),
        observer=ObserverSpec(iota, obs_poles, relax, limit, max_rejects),
        ts=ts,
        codegen=codegen,
        rig=rig,
        source_sha256=source_sha256,
        comparison=comparison,
    )


def _comparison(table: Table | None, n: int) -> ComparisonSpec | None:
    """``[comparison]``: kind = "tuned-linear", disturbance_order, controller and observer
    (each { poles = ... } or { gains = [...] }, as in [controller] and [observer])."""
    if table is None:
        return None
    kind = table.string("kind", choices=COMPARISON_KINDS)
    m = table.integer("disturbance_order", minimum=1, maximum=MAX_ORDER - n)
    ctrl = table.table("controller")
    controller = _characteristic(ctrl, n, constant_first=True)
    ctrl.finish()
    obs = table.table("observer")
    observer = _characteristic(obs, n + m)
    obs.finish()
    table.finish()
    return ComparisonSpec(kind, m, controller, observer)


def parse_spec_text(text: str, where: str = "spec") -> Spec:
    return parse_spec(parse_toml(text, where), hashlib.sha256(text.encode()).hexdigest())


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file; a missing, unreadable or oversized file is a SpecError too."""
    return parse_spec_text(read_spec_text(path), str(path))
