"""The implicit solve's mathematics (rftc.designer.implicit) against the equations and
against roots computed by mpmath: the reduction to P(s), the upper bound the Newton
iteration starts from, its monotone descent, and the least count that reaches the root."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.implicit import SETTLED, chain_solve, crossings, newton_model
from rftc.designer.spec.model import load_spec, parse_spec

mp.mp.dps = 40
EPS = {"double": float(np.finfo(np.float64).eps), "float": float(np.finfo(np.float32).eps)}


def _paper(ts: str = "1e-4"):
    spec = load_spec("examples/paper-manipulator.toml")
    return derive(dataclasses.replace(spec, ts=Fraction(ts), codegen=dataclasses.replace(spec.codegen, scheme="implicit")))


def _order(n: int, m: int, iota: str, ts: str):
    doc = minimal_doc(n, m)
    doc["observer"].update(iota=iota, relax_parity=True)
    doc["sampling"]["period"] = ts
    doc["codegen"] = {"scheme": "implicit"}
    return derive(parse_spec(doc))


DESIGNS = {
    "paper": lambda: _paper(),
    "paper 3 ms": lambda: _paper("3e-3"),
    "(1,1) -1/3": lambda: _order(1, 1, "-1/3", "1e-3"),
    "(3,4) -2/19": lambda: _order(3, 4, "-2/19", "1e-2"),
}


def test_the_paper_coefficients_by_hand():
    d = _paper()
    sol = chain_solve(d, d.spec.ts, "double")
    # ℓ = (600, 144000, 1.728e7, 1.0368e9, 2.48832e10) (DESIGN.md §2), Ts = 1e-4
    assert sol.a == (Fraction(6, 100), Fraction(144, 100000), Fraction(1728, 100000000), Fraction(10368, 10**11), Fraction(248832, 10**15))
    assert (sol.p, sol.q, sol.r) == (2, 15, 5)  # ι = −2/15; s^5 is the last term's power
    assert [sol.degree(k) for k in range(6)] == [15, 13, 11, 9, 7, 5]
    lin = chain_solve(d.baseline(), d.spec.ts, "double")
    assert lin.linear and lin.iterations == 0 and lin.inverse_gain == 1 / (1 + sum(sol.a))


@pytest.mark.parametrize("key", sorted(DESIGNS))
def test_g_is_the_polynomial_in_s(key):
    # g(e) = e + Σ a_k·sig(e)^(kι+1) written from the design's own powers, against
    # P(s) = s^q + Σ a_k s^(q − kp) at s = |e|^(1/q)
    d = DESIGNS[key]()
    sol = chain_solve(d, d.spec.ts, "double")
    for e in (mp.mpf("1e-200"), mp.mpf("3.7e-9"), mp.mpf("0.42"), mp.mpf(17)):
        g = e + sum(mp.mpf(a.numerator) / a.denominator * e ** (mp.mpf(p.numerator) / p.denominator) for a, p in zip(sol.a, d.varrho))
        s = e ** (mp.mpf(1) / sol.q)
        poly = s**sol.q + sum(mp.mpf(a.numerator) / a.denominator * s ** sol.degree(k) for k, a in enumerate(sol.a, 1))
        assert abs(poly / g - 1) < mp.mpf("1e-35")


def _roots(sol, w: np.ndarray, guess: np.ndarray) -> list[mp.mpf]:
    """The root of P(s) = w in mpmath, by bisection inside ±1 % of ``guess``."""
    a = [mp.mpf(v.numerator) / v.denominator for v in sol.a]

    def poly(s):
        return s**sol.q + sum(a[k - 1] * s ** sol.degree(k) for k in range(1, sol.N + 1))

    out = []
    for wi, gi in zip(w, guess):
        target = mp.mpf(float(wi))
        lo, hi = mp.mpf(float(gi)) * mp.mpf("0.99"), mp.mpf(float(gi)) * mp.mpf("1.01")
        assert poly(lo) < target < poly(hi)  # the guess is within 1 %: bracket it
        for _ in range(110):  # bisection: 2^-110 of 2 % is below 1e-34
            mid = (lo + hi) / 2
            lo, hi = (lo, mid) if poly(mid) > target else (mid, hi)
        out.append((lo + hi) / 2)
    return out


def _points(sol, per_decade: int = 2) -> np.ndarray:
    low, high = sol.z_range
    grid = np.logspace(math.log10(low), math.log10(high), int((math.log10(high) - math.log10(low)) * per_decade) + 1)
    return np.unique(np.concatenate([grid, crossings(sol, low, high)]))


@pytest.mark.slow
@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize("key", sorted(DESIGNS))
def test_newton_descends_from_an_upper_bound_and_stops_at_the_root(key, scalar):
    d = DESIGNS[key]()
    sol = chain_solve(d, d.spec.ts, scalar)
    w = _points(sol).astype(np.float32 if scalar == "float" else np.float64)
    iterates = [newton_model(sol, w, k, scalar).astype(float) for k in range(sol.iterations + 1)]
    roots = np.array([float(r) for r in _roots(sol, w, iterates[-1])])
    eps = EPS[scalar]
    # the start is above the root and every step goes down, never below it (to round-off)
    settled = roots * (1 + SETTLED * eps)  # at the root, round-off moves an iterate by a few eps
    for before, after in zip(iterates, iterates[1:]):
        assert np.all(after <= np.maximum(before * (1 + 2 * eps), settled))
        assert np.all(after >= roots * (1 - SETTLED * eps))
    # the start exp(λ) is an upper bound up to its own round-off, ~eps·|λ| (λ = ln s is
    # rounded before the exp): where one term alone makes g, the bound is the root itself
    assert np.all(iterates[0] >= roots * (1 - 4 * eps * (1 + np.abs(np.log(roots)))))
    # the count is the least that reaches the root: one fewer does not
    assert np.max(np.abs(iterates[-1] / roots - 1)) <= SETTLED * eps
    assert np.max(np.abs(iterates[-2] / roots - 1)) > SETTLED * eps


def test_the_range_stops_where_the_last_term_would_be_subnormal():
    d = _order(3, 4, "-2/19", "1")  # Ts·ω = 40: a_N = 40^7, |z|/a_N subnormal below 3.6e-297
    sol = chain_solve(d, d.spec.ts, "double")
    assert sol.a[-1] == 40**7 and sol.z_range[0] == pytest.approx(2 * 40**7 * np.finfo(float).tiny, rel=1e-12, abs=0)
    assert chain_solve(_paper(), Fraction(1, 10000), "double").z_range == (1e-300, 1e3)
