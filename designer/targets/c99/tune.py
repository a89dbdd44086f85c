"""The C of ``codegen.tunable`` (a helper of the c99 target, no TARGET): gains in the state, recomputed by ``NAME_set_<parameter>``.

The gains of a family in bandwidth form are polynomials in (ω, ζ[, κ]) with positive
integer coefficients (``rftc.designer.symbolic``). The parameters not listed in
``codegen.tunable`` are substituted exactly (sympy, rationals), so each gain is a
polynomial in the tunable ones alone with positive rational coefficients; it is printed
term by term, every coefficient through the target's literal printer, so the C holds the
same numbers a regeneration would print.

Rounding. Every term is positive, so nothing cancels and the computed gain is
g·(1 + θ) with |θ| ≤ γ_K = K·u/(1 − K·u), u the unit roundoff, where K counts the
roundings on the longest path of the printed evaluation: k − 1 for a power x^k (any
chain of products), one per product (none for a coefficient that is a power of two),
one for a coefficient that the type cannot hold exactly, one per addition a term passes
through. A regeneration at the same value prints RN(g), the exact gain rounded once. So
a gain with K ≤ 1 (one correctly rounded operation on exact operands, e.g. ω², 2·ζ·ω,
κ + 4·ω) is bit-identical to the regeneration's, and any other is within K + 1/2 ulp of
it (|c − RN(g)| ≤ γ_K·g + ulp/2, g < 2·2^e = 2^53·ulp; tests/test_tunable.py measures
it). The bound assumes no intermediate underflow; the set function refuses gains that
are not normal numbers.

Terms are summed in increasing order of their own roundings, so the terms with the
longest products pass through the fewest additions.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.targets.c99.tunable import TUNABLE_OFF, TunableC

if TYPE_CHECKING:
    import sympy
from rftc.designer.tunable import FIELD, OK, OUTSIDE, UNREPRESENTABLE, c_name, check_tunable, symbol_name, value_in_c

#: the arrays of each section's gains: state member, size macro, the parameter name in the
#: static functions, the gain symbol
_ARRAYS = {"observer": ("ell", "NX", "L", "l"), "controller": ("c", "N", "C", "c")}


@dataclass(frozen=True)
class GainLine:
    """One gain of a tunable family: its index, formula, C expression and rounding count K."""

    symbol: str
    formula: str
    expression: str
    roundings: int

    @property
    def bit_identical(self) -> bool:
        """One correctly rounded operation (or none) on exact operands: RN(g) itself."""
        return self.roundings <= 1


def _power_of_two(value: Fraction) -> bool:
    p, q = value.numerator, value.denominator
    return p > 0 and (p & (p - 1)) == 0 and (q & (q - 1)) == 0 and (p == 1 or q == 1)


def _chain(k: int) -> list[tuple[int, int]]:
    """(power, the power it is made from) for x^2..x^k: squares where k is even, x^(k−1)·x where odd."""
    if k <= 1:
        return []
    below = k // 2 if k % 2 == 0 else k - 1
    return [*_chain(below), (k, below)]


class _Powers:
    """The locals x_2 = x·x, x_3 = x_2·x, … one gain function needs."""

    def __init__(self, real: str) -> None:
        self.real = real
        self.needed: dict[str, set[int]] = {}

    def use(self, var: str, k: int) -> str:
        self.needed.setdefault(var, set()).add(k)
        return _power_name(var, k)

    def lines(self) -> list[str]:
        out = []
        for var, ks in self.needed.items():
            made = dict(step for k in ks for step in _chain(k))
            for k in sorted(made):
                b = made[k]
                rhs = f"{_power_name(var, b)} * {_power_name(var, b)}" if 2 * b == k else f"{_power_name(var, b)} * {var}"
                out.append(f"const {self.real} {_power_name(var, k)} = {rhs};")
        return out


def _power_name(var: str, k: int) -> str:
    return var if k == 1 else f"{var}_{k}"


def _gain_lines(expr: sympy.Expr, tuned: list[sympy.Symbol], pr_literal: object, ctype: str, powers: _Powers) -> tuple[str, int]:
    """The C of one gain and its rounding count K (module docstring)."""
    import sympy

    poly = sympy.Poly(expr, *tuned)
    terms = []
    for exps, coeff in poly.terms():
        value = Fraction(int(coeff.p), int(coeff.q))
        if value <= 0:
            raise AssertionError(f"a bandwidth family's gain has a non-positive coefficient: {expr}")
        factors, roundings = [], 0
        if value != 1 or not any(exps):
            factors.append(pr_literal(value, "a coefficient of the gain formula"))  # type: ignore[operator]
            roundings += 0 if value_in_c(value, ctype) == value else 1
        for sym, k in zip(tuned, exps, strict=True):
            if k:
                factors.append(powers.use(str(sym), k))
                roundings += k - 1
        products = len(factors) - 1
        if value != 1 and any(exps) and _power_of_two(value):
            products -= 1  # 2^j·x is exact
        terms.append((roundings + products, " * ".join(factors)))
    terms.sort(key=lambda t: t[0])
    count = len(terms)
    worst = max(r + (count - 1 if i == 0 else count - i) for i, (r, _) in enumerate(terms)) if count > 1 else terms[0][0]
    return " + ".join(text for _, text in terms), worst


@dataclass(frozen=True)
class Section:
    """One tunable family: its gains in the tunable parameters and the C that computes them."""

    which: str
    parameters: list[tuple[int, str, str]]  # (index in param[], parameter name, symbol)
    fixed: list[str]
    gains: list[GainLine]
    powers: list[str]


def sections(design: Design, literal: object) -> list[Section]:
    """The tunable families of ``design``, controller gains c_1..c_n, observer ℓ_1..ℓ_N."""
    # sympy loads only here: the target registry imports this module on every command
    import sympy

    from rftc.designer.symbolic import family

    spec = design.spec
    tunable = spec.codegen.tunable
    chars = {"observer": spec.observer.poles, "controller": spec.controller.poles}
    real = f"{design.name}_real"
    out = []
    for which in ("observer", "controller"):
        mine = [(i, p) for i, p in enumerate(tunable) if p.startswith(f"{which}.")]
        if not mine:
            continue
        fam = family(chars[which], which)
        assert fam is not None  # check_tunable: bandwidth form
        if not fam.certified_for_all:
            raise SpecError(
                FIELD, f"{which}: the positive-coefficient certificate does not cover every positive value, so no run-time value can be certified", mine[0][1]
            )
        by_name = {str(s): s for s in fam.symbols}
        tuned = [by_name[symbol_name(p)] for _, p in mine]
        fixed = {s: v for s, v in fam.values.items() if s not in tuned}
        powers = _Powers(real)
        gains = []
        symbol = _ARRAYS[which][3]
        for k, g in enumerate(fam.gains, 1):
            reduced = sympy.expand(g.subs({s: sympy.Rational(v.numerator, v.denominator) for s, v in fixed.items()}))
            text, worst = _gain_lines(reduced, tuned, literal, spec.codegen.scalar, powers)
            gains.append(GainLine(f"{symbol}_{k}", str(g), text, worst))
        out.append(
            Section(
                which,
                [(i, p, symbol_name(p)) for i, p in mine],
                [f"{s} = {ff(v)}" for s, v in fixed.items()],
                gains,
                powers.lines(),
            )
        )
    return out


def gain_function(sec: Section, real: str, symbol: str, lead: str, signature: str) -> list[str]:
    """The C function that computes ``sec``'s gains from its parameters ``p``: ``lead``
    opens its comment (a joint's name, or nothing), ``signature`` is its declaration."""
    args = ", ".join(f"{sym} = p[{i}]" for i, _, sym in sec.parameters)
    lines = [
        f"/* {lead}{symbol}_1..{symbol}_{len(sec.gains)} of the {sec.which}'s family at {args}"
        + (f" ({', '.join(sec.fixed)} from the spec)" if sec.fixed else "")
        + ".",
        " * Every term is positive: the gain with K roundings is within K + 1/2 ulp of the exact",
        " * gain rounded once (a regeneration's literal), and equal to it for K <= 1 (c99_tune.py). */",
        signature,
        "{",
    ]
    lines += [f"    const {real} {sym} = p[{i}];" for i, _, sym in sec.parameters]
    lines += [f"    {line}" for line in sec.powers]
    for k, gain in enumerate(sec.gains):
        lines.append(f"    g[{k}] = {gain.expression}; /* {gain.symbol} = {gain.formula}; K = {gain.roundings} */")
    return [*lines, "}"]


def _gain_function(design: Design, sec: Section) -> list[str]:
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"
    _, size, _, symbol = _ARRAYS[sec.which]
    return gain_function(sec, real, symbol, "", f"static void {name}_{sec.which}_gains_(const {real} p[{upper}_NP], {real} g[{upper}_{size}])")


def _set_function(design: Design, sec: Section, index: int, parameter: str, sym: str) -> list[str]:
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"
    member, size, _, _ = _ARRAYS[sec.which]
    return [
        f"int {name}_set_{c_name(parameter)}({name}_state *s, {real} value)",
        "{",
        f"    {real} p[{upper}_NP], g[{upper}_{size}];",
        "    int j;",
        f"    if (!(value > 0) || !isfinite(value)) return {upper}_SET_OUTSIDE; /* the certified set: {sym} > 0, finite */",
        f"    for (j = 0; j < {upper}_NP; ++j) p[j] = s->param[j];",
        f"    p[{index}] = value;",
        f"    {name}_{sec.which}_gains_(p, g);",
        f"    for (j = 0; j < {upper}_{size}; ++j) {{",
        f"        if (!isnormal(g[j])) return {upper}_SET_UNREPRESENTABLE; /* overflow or underflow in {real} */",
        "    }",
        f"    for (j = 0; j < {upper}_{size}; ++j) s->{member}[j] = g[j];",
        f"    s->param[{index}] = value;",
        f"    return {upper}_SET_OK;",
        "}",
    ]


def tunable_c(design: Design, literal: object) -> TunableC:
    """The template pieces of ``codegen.tunable`` (:data:`OFF` when it is empty)."""
    spec = design.spec
    if not spec.codegen.tunable:
        return TUNABLE_OFF
    check_tunable(list(spec.codegen.tunable), spec.controller.poles, spec.observer.poles, spec.codegen.scheme)
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"

    printed = literal

    def cast(value: object, what: str) -> str:
        # cast like every constant: an overriding NAME_REAL then meets no bare literal
        return f"({real}){printed(value, what)}"  # type: ignore[operator]

    literal = cast
    secs = sections(design, literal)
    chars = {"observer": spec.observer.poles, "controller": spec.controller.poles}
    defines = [
        f"#define {upper}_NP {len(spec.codegen.tunable)} /* tunable parameters: {', '.join(spec.codegen.tunable)} */",
        f"#define {upper}_SET_OK {OK}",
        f"#define {upper}_SET_OUTSIDE {OUTSIDE} /* not finite and > 0: outside the certified set; gains kept */",
        f"#define {upper}_SET_UNREPRESENTABLE {UNREPRESENTABLE} /* a gain overflows or underflows {real}; gains kept */",
    ]
    declarations = [
        "/* Run-time tuning (codegen.tunable): each call recomputes the family's gains from the",
        " * formulas in the bandwidth parameters and stores them in s; init sets the spec's.",
        f" * Returns {upper}_SET_OK, or {upper}_SET_OUTSIDE / {upper}_SET_UNREPRESENTABLE and changes nothing.",
        " * The Routh certificate holds for every positive value (rftc design); the sampled",
        " * loop at the new value is as verified as a regeneration at it would be: not by this call. */",
    ]
    declarations += [f"int {name}_set_{c_name(p)}({name}_state *s, {real} value);" for p in spec.codegen.tunable]
    init = [f"s->ell[{k}] = {upper}_L{k + 1}_;" for k in range(design.N)]
    init += [f"s->c[{i}] = {upper}_C{i + 1}_;" for i in range(design.n)]
    for j, p in enumerate(spec.codegen.tunable):
        section, key = p.split(".")
        init.append(f"s->param[{j}] = {literal(getattr(chars[section], key), p)}; /* {p} */")
    functions: list[str] = []
    for sec in secs:
        functions += ["", *_gain_function(design, sec)]
        for index, parameter, sym in sec.parameters:
            functions += ["", *_set_function(design, sec, index, parameter, sym)]
    return TunableC(
        defines=defines,
        declarations=declarations,
        init_lines=init,
        functions=functions,
        observer_param=f", const {real} L[{upper}_NX]",
        law_param=f", const {real} C[{upper}_N]",
        law_arg=", s->c",
    )
