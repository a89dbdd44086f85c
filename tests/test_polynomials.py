"""Poles -> coefficients, checked against two independent methods.

Exact: sympy expands prod(s - p) with its own rational complex arithmetic.
Numeric: numpy's companion-matrix root finder recovers well-separated poles.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from rftc.designer.errors import SpecError
from rftc.designer.polynomials import from_bandwidth, from_poles, roots_match, validate_poles

# A pole set: reals and conjugate pairs, all exact rationals.
_re = st.fractions(min_value=-12, max_value=F(-1, 4), max_denominator=8)
_im = st.fractions(min_value=F(1, 4), max_value=12, max_denominator=8)


@st.composite
def stable_poles(draw, max_degree: int = 16):
    degree = draw(st.integers(1, max_degree))
    poles: list[tuple[F, F]] = []
    while len(poles) < degree:
        if degree - len(poles) >= 2 and draw(st.booleans()):
            a, b = draw(_re), draw(_im)
            poles += [(a, b), (a, -b)]
        else:
            poles.append((draw(_re), F(0)))
    return tuple(draw(st.permutations(poles)))


def _sympy_coeffs(poles):
    s = sympy.Symbol("s")
    expr = sympy.Integer(1)
    for a, b in poles:
        expr *= s - (sympy.Rational(a.numerator, a.denominator) + sympy.I * sympy.Rational(b.numerator, b.denominator))
    coeffs = sympy.Poly(sympy.expand(expr), s).all_coeffs()
    out = []
    for c in coeffs[1:]:
        re_part, im_part = c.as_real_imag()
        assert im_part == 0
        out.append(F(int(re_part.p), int(re_part.q)))
    return tuple(out)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(stable_poles())
def test_coefficients_match_sympy_expansion(poles):
    validate_poles(poles, len(poles), "p")
    coeffs = from_poles(poles)
    assert coeffs == _sympy_coeffs(poles)
    assert roots_match(coeffs, poles)


@st.composite
def separated_poles(draw):
    """Distinct poles on a grid, so a double-precision root finder can resolve them."""
    grid = [(F(-re), F(im)) for re in range(1, 9) for im in range(0, 5)]
    chosen = draw(st.lists(st.sampled_from(grid), min_size=1, max_size=16, unique=True))
    poles: list[tuple[F, F]] = []
    for a, b in chosen:
        group = [(a, b), (a, -b)] if b else [(a, b)]
        if len(poles) + len(group) <= 16:
            poles += group
    return tuple(poles)


@settings(max_examples=150, deadline=None)
@given(separated_poles())
def test_numeric_roots_recover_the_poles(poles):
    coeffs = from_poles(poles)
    found = np.roots([1.0, *map(float, coeffs)])
    want = np.array([complex(float(a), float(b)) for a, b in poles])
    cost = np.abs(found[:, None] - want[None, :])
    rows, cols = linear_sum_assignment(cost)
    # A 16th-degree polynomial with roots up to |8+4j| loses digits in the root finder;
    # 1e-3 relative is far below the grid's spacing of 1, so no mismatch can hide in it.
    assert np.max(cost[rows, cols] / np.abs(want[cols])) < 1e-3


def test_roots_match_detects_a_wrong_multiplicity():
    double = ((F(-1), F(0)), (F(-1), F(0)))
    assert roots_match(from_poles(double), double)
    assert not roots_match(from_poles(((F(-1), F(0)), (F(-2), F(0)))), double)


@pytest.mark.parametrize(
    ("poles", "rule"),
    [
        (((F(-1), F(0)),), "exactly 2 poles"),
        (((F(-1), F(0)), (F(0), F(0))), "negative real part"),
        (((F(-1), F(0)), (F(2), F(0))), "negative real part"),
        (((F(0), F(3)), (F(0), F(-3))), "negative real part"),
        (((F(-1), F(3)), (F(-1), F(-2))), "conjugate pairs"),
        (((F(-1), F(3)), (F(-2), F(0))), "conjugate pairs"),
    ],
)
def test_invalid_pole_sets_are_rejected(poles, rule):
    with pytest.raises(SpecError) as err:
        validate_poles(poles, 2, "controller.poles")
    assert rule in str(err.value) and str(err.value).startswith("controller.poles: ")


@pytest.mark.parametrize("degree", range(1, 9))
def test_bandwidth_form_with_unit_damping_is_a_binomial(degree):
    """ζ = 1, κ = ω puts every pole at -ω: the coefficients are C(N, k)·ω^k."""
    from math import comb

    assert from_bandwidth(degree, F(7), F(1), F(7)) == tuple(F(comb(degree, k) * 7**k) for k in range(1, degree + 1))
