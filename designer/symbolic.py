"""The symbolic path: gains and Routh certificates as formulas in the bandwidth parameters.

A polynomial stated in bandwidth form, p(s) = (s+κ)^(N mod 2)·(s²+2ζωs+ω²)^⌊N/2⌋, is a
family, not a point. Here sympy expands it into gains that are polynomials in (ω, ζ, κ)
(κ only when the spec states it; otherwise κ = ω) and runs the Routh array on the family.

The Routh array is run fraction-free: each new row is divided exactly by the pivot two
rows up (a Bareiss-style step), so every first-column entry f_k is a *polynomial* in the
parameters and the ordinary Routh entries are r_k = f_k / f_(k−1). When every f_k has
only positive coefficients, each is positive for every positive parameter value, hence
so is every r_k: the family is Hurwitz on the whole admissible set. Where a coefficient
is negative that sufficient test is silent, and the condition f_k > 0 is reported as an
inequality and checked exactly at the spec's values.

sympy is imported here only, and this module only by the commands that need it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy

from rftc.designer.polynomials import SYMBOLIC_PATH, Characteristic

#: suffix of the parameter symbols of each polynomial (the paper's ω_o, ω_c)
SUFFIX = {"controller": "c", "observer": "o"}


@dataclass(frozen=True)
class Family:
    """One characteristic polynomial in bandwidth form, symbolically.

    ``gains`` are in rftc's order (c_1..c_n for the controller, ℓ_1..ℓ_N for the observer);
    ``routh`` holds r_0..r_N as rational functions, ``fraction_free`` the polynomials f_k.
    """

    which: str
    degree: int
    symbols: tuple[sympy.Symbol, ...]
    values: dict[sympy.Symbol, Fraction]
    kappa_is_omega: bool
    coefficients: tuple[sympy.Expr, ...]
    gains: tuple[sympy.Expr, ...]
    fraction_free: tuple[sympy.Poly, ...]
    routh: tuple[sympy.Expr, ...]
    proved: tuple[bool, ...]

    @property
    def certified_for_all(self) -> bool:
        """Every Routh entry is positive for every positive parameter value (proved)."""
        return all(self.proved)

    @property
    def admissible_set(self) -> str:
        """The set the certificate covers, in words: "all ω_o > 0, ζ_o > 0, κ_o > 0"."""
        names = ", ".join(f"{display(s)} > 0" for s in self.symbols)
        x = SUFFIX[self.which]
        return f"all {names}" + (f" (κ_{x} = ω_{x})" if self.kappa_is_omega and self.degree % 2 else "")

    @property
    def gain_symbol(self) -> str:
        return "c" if self.which == "controller" else "l"

    def conditions(self) -> list[tuple[str, bool]]:
        """(f_k > 0 as text, holds at the spec's values) for the entries the sufficient test did not prove."""
        out = []
        for k, (f, ok) in enumerate(zip(self.fraction_free, self.proved, strict=True)):
            if not ok:
                expr = sympy.factor(f.as_expr())
                out.append((f"f_{k} = {expr} > 0", evaluate(f.as_expr(), self.values) > 0))
        return out

    def at_values(self) -> tuple[Fraction, ...]:
        """The gains evaluated exactly at the spec's parameter values."""
        return tuple(evaluate(g, self.values) for g in self.gains)


def evaluate(expr: sympy.Expr, values: dict[sympy.Symbol, Fraction]) -> Fraction:
    """An exact rational value of ``expr`` at rational parameter values."""
    exact = expr.subs({s: sympy.Rational(v.numerator, v.denominator) for s, v in values.items()})
    if not isinstance(exact, sympy.Rational):
        raise ValueError(f"not rational: {exact}")
    return Fraction(int(exact.p), int(exact.q))


def _fraction_free_column(coeffs: list[Any], zero: Any, one: Any) -> list[Any]:
    """f_0..f_N of the fraction-free Routh array over a sparse polynomial ring (exact division)."""
    degree = len(coeffs) - 1
    width = degree // 2 + 1
    rows = [coeffs[0::2], coeffs[1::2]]
    rows = [row + [zero] * (width - len(row)) for row in rows]
    column = [rows[0][0], rows[1][0]]
    pivot_two_up = one
    for _ in range(degree - 1):
        upper, lower = rows[-2], rows[-1]
        if lower[0] == zero:
            break  # the family is not Hurwitz at any value where this holds identically
        # exquo raises ExactQuotientFailed if a step were not exact: it always is (Bareiss).
        new = [(lower[0] * upper[j + 1] - upper[0] * lower[j + 1]).exquo(pivot_two_up) for j in range(width - 1)]
        new.append(zero)
        pivot_two_up = upper[0]
        rows.append(new)
        column.append(new[0])
    return column


def family(char: Characteristic, which: str) -> Family | None:
    """The symbolic family of ``char`` when it is stated in bandwidth form, else None.

    Examples
    --------
    >>> from fractions import Fraction
    >>> from rftc.designer.polynomials import SYMBOLIC_PATH, Characteristic
    >>> f = family(Characteristic(2, bandwidth=Fraction(60), damping=Fraction(1), kappa=Fraction(60)), "controller")
    >>> [str(g) for g in f.gains]
    ['omega_c**2', '2*omega_c*zeta_c']
    >>> f.at_values(), f.admissible_set
    ((Fraction(3600, 1), Fraction(120, 1)), 'all ω_c > 0, ζ_c > 0')
    """
    if char.form != "bandwidth":
        return None
    assert char.bandwidth is not None and char.damping is not None and char.kappa is not None
    x = SUFFIX[which]
    omega, zeta = sympy.Symbol(f"omega_{x}", positive=True), sympy.Symbol(f"zeta_{x}", positive=True)
    values = {omega: char.bandwidth, zeta: char.damping}
    odd = char.degree % 2 == 1
    kappa: sympy.Expr = omega
    symbols: tuple[sympy.Symbol, ...] = (omega, zeta)
    if odd and char.kappa_stated:
        kappa_symbol = sympy.Symbol(f"kappa_{x}", positive=True)
        kappa, symbols = kappa_symbol, (omega, zeta, kappa_symbol)
        values[kappa_symbol] = char.kappa
    s = sympy.Symbol("s")
    poly = sympy.Poly((s + kappa) ** int(odd) * (s**2 + 2 * zeta * omega * s + omega**2) ** (char.degree // 2), s)
    coeffs = [sympy.expand(c) for c in poly.all_coeffs()]
    lower = tuple(coeffs[1:])
    gains = lower if which == "observer" else tuple(reversed(lower))
    ring, *_ = sympy.ring(symbols, sympy.ZZ)
    column = [f.as_expr() for f in _fraction_free_column([ring.from_expr(c) for c in coeffs], ring.zero, ring.one)]
    routh = [column[0]] + [column[k] / column[k - 1] for k in range(1, len(column))]
    proved = tuple(f != 0 and all(c > 0 for c in sympy.Poly(f, *symbols).coeffs()) for f in column)
    polys = tuple(sympy.Poly(f, *symbols) for f in column)
    return Family(which, char.degree, symbols, values, not (odd and char.kappa_stated), tuple(coeffs), gains, polys, tuple(routh), proved)


def printable(expr: Any) -> str:
    """A string sympy parses back (``sympy.parse_expr``) to the same expression."""
    return str(expr)


_GREEK = (("omega_", "ω_"), ("zeta_", "ζ_"), ("kappa_", "κ_"))
_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def display(expr: Any) -> str:
    """A formula for people: ``κ_o + 4·ω_o·ζ_o``, ``ω_o⁵`` (every integer power a superscript,
    so that ``**`` never meets the ``*`` → ``·`` replacement)."""
    text = str(expr)
    for old, new in _GREEK:
        text = text.replace(old, new)
    text = re.sub(r"\*\*(\d+)", lambda match: match.group(1).translate(_SUPERSCRIPT), text)
    return text.replace("*", "·")


@dataclass(frozen=True)
class PrintedFormula:
    """A formula the paper prints, next to the expansion and their difference."""

    symbol: str
    printed: sympy.Expr
    derived: sympy.Expr
    difference: sympy.Expr  # printed − derived, expanded; 0 when they agree

    @property
    def agrees(self) -> bool:
        return bool(self.difference == 0)


def compare_printed(fam: Family, printed: dict[str, sympy.Expr]) -> list[PrintedFormula]:
    """Each printed formula (keyed by the paper's symbol, in rftc's gain order) against the
    expansion; a misprint shows as a non-zero expanded difference, found by sympy."""
    if not printed:
        return []
    out = []
    for (symbol, formula), derived in zip(printed.items(), fam.gains, strict=True):
        out.append(PrintedFormula(symbol, formula, derived, sympy.expand(formula - derived)))
    return out


def families(controller: Characteristic, observer: Characteristic) -> dict[str, Family | None]:
    """The symbolic family of each polynomial ({"controller": …, "observer": …}), None where numeric."""
    return {"controller": family(controller, "controller"), "observer": family(observer, "observer")}


def family_to_dict(fam: Family, printed: list[PrintedFormula]) -> dict[str, Any]:
    """JSON of a family; every formula is a string ``sympy.parse_expr`` reads back."""
    return {
        "path": SYMBOLIC_PATH,
        "parameters": {printable(s): str(v) for s, v in fam.values.items()},
        "gains": [printable(g) for g in fam.gains],
        "routh_first_column": [printable(r) for r in fam.routh],
        "fraction_free_column": [printable(f.as_expr()) for f in fam.fraction_free],
        "certified_for_all": fam.certified_for_all,
        "admissible_set": fam.admissible_set if fam.certified_for_all else None,
        "conditions": [{"condition": text, "holds_at_spec": holds} for text, holds in fam.conditions()],
        "paper": [
            {"symbol": p.symbol, "printed": printable(p.printed), "derived": printable(p.derived), "difference": printable(p.difference), "agrees": p.agrees}
            for p in printed
        ],
    }


def summary_lines(fam: Family, printed: list[PrintedFormula]) -> list[str]:
    """The lines ``rftc design`` prints for one family."""
    g = fam.gain_symbol
    lines = [f"  {g}_{k} = {display(e)}" for k, e in enumerate(fam.gains, 1)]
    if fam.certified_for_all:
        lines.append(f"  Hurwitz for {fam.admissible_set}: every fraction-free Routh entry is a polynomial with positive coefficients")
    else:
        lines.append("  the positive-coefficient test does not cover every Routh entry; conditions at the spec's values:")
        lines += [f"    {text}: {'holds' if holds else 'FAILS'}" for text, holds in fam.conditions()]
    for p in printed:
        if p.agrees:
            lines.append(f"  paper's {p.symbol} = {display(p.printed)}: agrees with the expansion")
        else:
            lines.append(f"  paper's {p.symbol} = {display(p.printed)} DIFFERS from the expansion {display(p.derived)} by {display(p.difference)} (a misprint)")
    return lines


def with_printed(controller: Characteristic, observer: Characteristic) -> dict[str, tuple[Family, list[PrintedFormula]] | None]:
    """Each family with the paper's printed formulas compared to it (None where numeric)."""
    from rftc.designer.paper_values import printed_formulas

    out: dict[str, tuple[Family, list[PrintedFormula]] | None] = {}
    for which, fam in families(controller, observer).items():
        out[which] = None if fam is None else (fam, compare_printed(fam, printed_formulas(which, fam.degree, fam.symbols)))
    return out
