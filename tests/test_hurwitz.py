"""Exact Routh–Hurwitz against the sign of the largest real part of the roots."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rftc.designer.hurwitz import routh
from rftc.designer.polynomials import from_poles

_re_any = st.fractions(min_value=-10, max_value=10, max_denominator=6).filter(lambda v: v != 0)
_im = st.fractions(min_value=F(1, 3), max_value=10, max_denominator=6)


@st.composite
def pole_sets(draw):
    """Poles with nonzero real parts of either sign; the truth is known exactly."""
    degree = draw(st.integers(1, 16))
    poles = []
    while len(poles) < degree:
        a = draw(_re_any)
        if degree - len(poles) >= 2 and draw(st.booleans()):
            b = draw(_im)
            poles += [(a, b), (a, -b)]
        else:
            poles.append((a, F(0)))
    return tuple(poles)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(pole_sets())
def test_routh_agrees_with_known_roots(poles):
    cert = routh(from_poles(poles))
    assert cert.hurwitz == all(a < 0 for a, _ in poles)
    if cert.hurwitz:
        assert len(cert.first_column) == len(poles) + 1 and all(v > 0 for v in cert.first_column)
    elif len(cert.first_column) == len(poles) + 1:
        # Routh's theorem: sign changes count the right-half-plane roots.
        changes = sum((a > 0) != (b > 0) for a, b in zip(cert.first_column, cert.first_column[1:]))
        assert changes == sum(1 for a, _ in poles if a > 0)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(-30, 30), min_size=1, max_size=12))
def test_routh_agrees_with_numpy_on_random_coefficients(coeffs):
    roots = np.roots([1.0, *map(float, coeffs)])
    largest = max(roots.real)
    if abs(largest) < 1e-6:  # too close to the axis for a float root finder to decide
        return
    assert routh(tuple(F(c) for c in coeffs)).hurwitz == (largest < 0)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 8), st.fractions(min_value=F(1, 10), max_value=20, max_denominator=10))
def test_marginal_polynomials_are_not_hurwitz(degree, omega):
    """A root at zero or a pair on the imaginary axis is never Hurwitz."""
    stable = tuple((F(-1), F(0)) for _ in range(degree))
    assert not routh(from_poles(((F(0), F(0)), *stable))).hurwitz
    assert not routh(from_poles(((F(0), omega), (F(0), -omega), *stable))).hurwitz


def test_textbook_example():
    """s^3 + s^2 + 2s + 8: first column 1, 1, -6, 8 (two right-half-plane roots)."""
    cert = routh((F(1), F(2), F(8)))
    assert cert.first_column == (1, 1, -6, 8) and not cert.hurwitz
