"""Characteristic polynomials, exactly: poles or bandwidths to monic coefficients.

A monic polynomial of degree N is held as its N lower coefficients, highest power first:
``(a_1, ..., a_N)`` for ``s^N + a_1 s^(N-1) + ... + a_N``. That is the order of the
observer gains (ℓ_k multiplies s^(N-k)); controller gains are the same list reversed.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_pole

Pole = tuple[Fraction, Fraction]  # (real part, imaginary part)

SYMBOLIC_PATH = "symbolic (bandwidth form)"
NUMERIC_PATH = "numeric (stated by poles or gains)"


@dataclass(frozen=True)
class Characteristic:
    """How a spec states a characteristic polynomial of a given degree (one form set)."""

    degree: int
    poles: tuple[Pole, ...] = ()
    bandwidth: Fraction | None = None
    damping: Fraction | None = None
    kappa: Fraction | None = None
    gains: tuple[Fraction, ...] = ()
    #: bandwidth form: κ was written in the spec (a parameter of its own); else κ = ω
    kappa_stated: bool = False

    @property
    def path(self) -> str:
        """Which derivation explains the gains: a bandwidth form is a family (sympy)."""
        return SYMBOLIC_PATH if self.form == "bandwidth" else NUMERIC_PATH

    @property
    def form(self) -> str:
        if self.poles:
            return "poles"
        if self.bandwidth is not None:
            return "bandwidth"
        return "gains"


def multiply(p: list[Fraction], q: list[Fraction]) -> list[Fraction]:
    """Product of two polynomials given by full coefficient lists, highest power first."""
    out = [Fraction(0)] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] += a * b
    return out


def from_poles(poles: tuple[Pole, ...]) -> tuple[Fraction, ...]:
    """Monic coefficients of prod (s - p); conjugate pairs combine into real quadratics."""
    full = [Fraction(1)]
    for re_part, im_part in poles:
        if im_part == 0:
            full = multiply(full, [Fraction(1), -re_part])
        elif im_part > 0:  # its conjugate is guaranteed by validate_poles
            full = multiply(full, [Fraction(1), -2 * re_part, re_part**2 + im_part**2])
    return tuple(full[1:])


def from_bandwidth(degree: int, omega: Fraction, zeta: Fraction, kappa: Fraction) -> tuple[Fraction, ...]:
    """Monic coefficients of (s+κ)^(degree mod 2)·(s²+2ζωs+ω²)^⌊degree/2⌋, the paper's shape."""
    full = [Fraction(1)]
    if degree % 2:
        full = multiply(full, [Fraction(1), kappa])
    for _ in range(degree // 2):
        full = multiply(full, [Fraction(1), 2 * zeta * omega, omega**2])
    return tuple(full[1:])


def coefficients(char: Characteristic) -> tuple[Fraction, ...]:
    """The monic coefficients a_1..a_N of the stated polynomial, highest power first."""
    if char.form == "poles":
        return from_poles(char.poles)
    if char.form == "bandwidth":
        assert char.bandwidth is not None and char.damping is not None and char.kappa is not None
        return from_bandwidth(char.degree, char.bandwidth, char.damping, char.kappa)
    return char.gains


def validate_poles(poles: tuple[Pole, ...], degree: int, field: str) -> None:
    """Count, stability (Re < 0) and conjugate pairing; SpecError names the first breach."""
    if len(poles) != degree:
        raise SpecError(field, f"must list exactly {degree} poles", len(poles))
    for pole in poles:
        if pole[0] >= 0:
            raise SpecError(field, "every pole must have a negative real part", format_pole(pole))
    upper = Counter(p for p in poles if p[1] > 0)
    lower = Counter((p[0], -p[1]) for p in poles if p[1] < 0)
    if upper != lower:
        odd = next(iter((upper - lower) + (lower - upper)))
        raise SpecError(field, "complex poles must come in conjugate pairs", format_pole(odd))


def _eval_derivative(full: list[Fraction], order: int, pole: Pole) -> Pole:
    """The order-th derivative of the polynomial at a complex rational point (Horner)."""
    degree = len(full) - 1
    coeffs = list(full)
    for _ in range(order):
        coeffs = [c * (degree - i) for i, c in enumerate(coeffs[:-1])]
        degree -= 1
    acc_re, acc_im = Fraction(0), Fraction(0)
    z_re, z_im = pole
    for c in coeffs:
        acc_re, acc_im = acc_re * z_re - acc_im * z_im + c, acc_re * z_im + acc_im * z_re
    return acc_re, acc_im


def roots_match(coeffs: tuple[Fraction, ...], poles: tuple[Pole, ...]) -> bool:
    """True when every pole is an exact root of the polynomial with its stated multiplicity.

    A pole of multiplicity k must annul the polynomial and its first k-1 derivatives; with
    the multiplicities summing to the degree that accounts for every root. Exact, no floats.
    """
    full = [Fraction(1), *coeffs]
    if len(poles) != len(coeffs):
        return False
    for pole, mult in Counter(poles).items():
        for order in range(mult):
            if _eval_derivative(full, order, pole) != (Fraction(0), Fraction(0)):
                return False
    return True
