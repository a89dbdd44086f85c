"""The symbolic path: gains and Routh certificates as formulas in the bandwidth parameters."""

from __future__ import annotations

import math
from fractions import Fraction as F

import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.hurwitz import routh
from rftc.designer.polynomials import Characteristic
from rftc.designer.spec.model import parse_spec
from rftc.designer.symbolic import evaluate, family, with_printed


def _band(degree, w, z, k=None):
    return Characteristic(degree, bandwidth=F(w), damping=F(z), kappa=F(k if k is not None else w), kappa_stated=k is not None)


@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 3), (3, 2), (4, 4), (6, 6)])
def test_substituting_the_spec_values_gives_the_numeric_gains(n, m):
    doc = minimal_doc(n, m)
    doc["controller"]["poles"] = {"bandwidth": "37/3", "damping": "7/10", "kappa": 5}
    doc["observer"]["poles"] = {"bandwidth": 41, "damping": "9/8"}
    design = derive(parse_spec(doc))
    fams = with_printed(design.spec.controller.poles, design.spec.observer.poles)
    assert fams["controller"][0].at_values() == design.c
    assert fams["observer"][0].at_values() == design.ell


def test_the_paper_observer_formulas_by_hand():
    """(s+κ)(s²+2ζωs+ω²)², expanded by hand: s⁵ + (κ+4ζω)s⁴ + (2ω²+4ζ²ω²+4ζωκ)s³ + …"""
    fam = family(_band(5, 120, 1, 120), "observer")
    w, z, k = fam.symbols
    by_hand = [k + 4 * z * w, 2 * w**2 + 4 * z**2 * w**2 + 4 * z * w * k, 4 * z * w**3 + 2 * w**2 * k + 4 * z**2 * w**2 * k, 4 * z * w**3 * k + w**4, w**4 * k]
    assert [sympy.expand(g - h) for g, h in zip(fam.gains, by_hand, strict=True)] == [0] * 5


def test_the_json_strings_parse_back(tmp_path):
    from rftc.designer.symbolic import family_to_dict

    fam = family(_band(5, 120, 1, 120), "observer")
    doc = family_to_dict(fam, [])
    local = {str(s): s for s in fam.symbols}
    for text, expr in zip(doc["gains"], fam.gains, strict=True):
        assert sympy.expand(sympy.parse_expr(text, local_dict=local) - expr) == 0


@settings(max_examples=30, deadline=None)
@given(
    degree=st.integers(1, 9),
    w=st.fractions(min_value=F(1, 100), max_value=F(1000), max_denominator=100),
    z=st.fractions(min_value=F(1, 100), max_value=F(10), max_denominator=100),
    k=st.fractions(min_value=F(1, 100), max_value=F(1000), max_denominator=100),
)
def test_the_symbolic_routh_column_agrees_with_the_numeric_one(degree, w, z, k):
    """Second method: the exact numeric Routh array at a sampled point of the family."""
    fam = family(_band(degree, w, z, k), "observer")
    numeric = routh(fam.at_values())
    assert numeric.hurwitz and fam.certified_for_all
    assert tuple(evaluate(r, fam.values) for r in fam.routh) == numeric.first_column


@pytest.mark.parametrize("degree", range(1, 13))
def test_every_bandwidth_family_up_to_twelve_is_certified_for_all_positive_parameters(degree):
    fam = family(_band(degree, 3, "1/2", 2), "observer")
    assert fam.certified_for_all and fam.conditions() == []
    assert fam.admissible_set.startswith("all ω_o > 0, ζ_o > 0")


def test_kappa_unstated_is_tied_to_omega():
    fam = family(_band(3, 10, 1), "controller")
    assert len(fam.symbols) == 2 and "κ_c = ω_c" in fam.admissible_set


def test_a_family_that_the_positive_coefficient_test_cannot_prove_reports_conditions():
    """A Hurwitz point of a family with a negative coefficient in a Routh entry: the
    sufficient test is silent and the exact condition is checked at the spec's values."""
    from rftc.designer.symbolic import Family

    fam = family(_band(3, 2, 1, 3), "observer")
    x = fam.symbols[0]
    poly = sympy.Poly(x**2 - x + 1, *fam.symbols)  # positive everywhere but has a negative coefficient
    forged = Family(**{**fam.__dict__, "fraction_free": (*fam.fraction_free[:-1], poly), "proved": (*fam.proved[:-1], False)})
    assert not forged.certified_for_all
    ((text, holds),) = forged.conditions()
    assert holds and "> 0" in text


def test_numeric_forms_stay_numeric():
    assert family(Characteristic(2, poles=((F(-1), F(0)), (F(-2), F(0)))), "controller") is None
    assert family(Characteristic(2, gains=(F(2), F(3))), "controller") is None


def test_deriving_the_formulas_for_n_12_is_quick_enough_to_not_need_a_cache():
    """Not a timing claim (see bench/design_time.py): a guard that degree 12 is not exponential."""
    fam = family(_band(12, 3, "1/2"), "observer")
    assert len(fam.gains) == 12 and math.isfinite(float(evaluate(fam.gains[-1], fam.values)))
