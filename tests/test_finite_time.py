"""The finite-time claim's study (verification/studies/finite_time.py) and its report section.

Why these assertions:
- The weights r_k = 1 + (k − 1)·ι make the observer's error field homogeneous of degree ι:
  f(Λ_λ·ε) = λ^ι·Λ_λ·f(ε), checked at random points with the design's own gains and
  powers. From it (module docstring) the chatter of estimate k shrinks by 2^(r_k/|ι|)
  per halving of Ts, and the forward-Euler observer's lag behind the sampled truth by 2;
  the estimates the law uses must shrink by a factor in between (20 % slack, since a
  floor is the maximum of a chattering error over a window). The last estimates of some
  n = 1 designs fall outside at some Ts (bench/observer_settling.py shows where), so the
  whole-observer statement is reported, not asserted.
- The linear GPIO has no chatter: its floors are the Euler lag alone and must shrink by
  2 (first order) within 5 %, floors below round-off excepted (for n = 1 its differenced
  estimates sit at 1e-13..1e-11 and do not shrink).
- A plant whose input gain differs from ψ0 breaks Assumption 1 (ξ holds Δψ·u): the floor
  of ξ̂_0 then no longer shrinks like a discretisation floor.
- The finite-time observer must reach its floor in finite time: the estimates the law
  uses settle within 0.1 s (25 time constants of the observer's poles at −40) for
  n, m ∈ 1..3 at Ts = 5e-4 s (measured 0.005–0.052 s), and sooner than the GPIO's.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from rftc.designer.design import derive
from rftc.reporting.finite_time import LINEAR_ROUND_OFF, ROUND_OFF, SLACK, _polynomial, claim_figures, finite_time_section, sooner
from rftc.verification.studies.chain import chain_run, chain_spec, floors
from rftc.verification.studies.finite_time import FLOOR_WINDOW, at_period, finite_time_study, homogeneity_factor

TS = Fraction(1, 2000)
ORDERS = [(n, m) for n in (1, 2, 3) for m in (1, 2, 3)]


@pytest.fixture(scope="module")
def studies():
    return {(n, m): finite_time_study(derive(chain_spec(n, m, TS))) for n, m in ORDERS}


def test_homogeneity_factor_by_hand():
    assert homogeneity_factor(Fraction(-2, 15), 1) == pytest.approx(2**7.5)  # r_1 = 1, 1/|ι| = 15/2
    assert homogeneity_factor(Fraction(-2, 15), 5) == pytest.approx(2**3.5)  # r_5 = 1 − 8/15 = 7/15
    assert math.isinf(homogeneity_factor(Fraction(0), 1))


@pytest.mark.parametrize(("n", "m"), [(1, 1), (2, 3), (3, 2), (4, 4)])
def test_the_error_field_is_homogeneous_with_the_weights_used(n, m):
    """ε̇_k = ε_{k+1} − ℓ_k·sig(ε_1)^(kι+1), ε̇_N = −ℓ_N·sig(ε_1)^(Nι+1) (ξ^(m) = 0)."""
    design = derive(chain_spec(n, m, TS))
    iota = float(design.spec.observer.iota)
    ell, powers = np.array([float(v) for v in design.ell]), np.array([float(v) for v in design.varrho])
    weights = 1 + np.arange(n + m) * iota

    def field(e: np.ndarray) -> np.ndarray:
        lead = np.sign(e[0]) * np.abs(e[0]) ** powers
        return np.append(e[1:], 0.0) - ell * lead

    rng = np.random.default_rng(17)
    for _ in range(20):
        e, lam = rng.normal(size=n + m), rng.uniform(0.1, 10)
        assert field(lam**weights * e) == pytest.approx(lam**iota * lam**weights * field(e), rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_law_estimates_floors_shrink_between_the_euler_and_the_homogeneity_factor(n, m, studies):
    s = studies[n, m]
    for e in s.law_estimates:
        if e.ft_floor_half < ROUND_OFF:
            continue
        assert SLACK * 2 <= e.ft_floor_factor <= e.ft_bound / SLACK, (e.label, e.ft_floor_factor, e.ft_bound)
    for e in s.estimates:
        if e.linear_floor_half >= LINEAR_ROUND_OFF:
            assert e.linear_floor_factor == pytest.approx(2, rel=0.05), e.label


@pytest.mark.slow
@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_the_ftso_reaches_its_floor_in_finite_time_and_before_the_gpio(n, m, studies):
    s = studies[n, m]
    assert s.settle(False, True) <= 0.1 and s.settle(False, True) < s.settle(True, True)


def test_a_biased_plant_does_not_have_a_discretisation_floor():
    design = derive(chain_spec(2, 1, TS))
    coarse, fine = (chain_run(d, psi_factor=1.2) for d in (design, at_period(design, TS / 2)))
    factor = floors(coarse.t, coarse.error, FLOOR_WINDOW)[2] / floors(fine.t, fine.error, FLOOR_WINDOW)[2]
    assert factor < SLACK * 2  # ξ̂_0: the bias Δψ·u stays whatever Ts


def test_sentences_follow_the_numbers():
    assert sooner(0.05, 0.5) == "the FTSO settles first, 10× sooner"
    assert sooner(0.4, 0.1) == "the GPIO settles first, 4× sooner"
    assert sooner(math.inf, 0.1) == "the GPIO settles first"
    assert sooner(math.inf, math.inf) == "neither settles within the run"
    assert _polynomial((1.0, -0.8, 0.3)) == "1 − 0.8·t + 0.3·t^2"


@pytest.mark.slow
def test_the_section_states_the_studys_numbers(studies):
    s = studies[2, 3]
    sec = finite_time_section(s, "manipulator")
    text = " ".join(b.text for b in sec.blocks)
    assert f"{s.settle(False, True):.3g} s with the FTSO and {s.settle(True, True):.3g} s with the GPIO" in text
    assert "not this spec's manipulator rig" in text
    assert claim_figures(s)["figures/finite_time.png"]().startswith(b"\x89PNG")
    rows = next(b for b in sec.blocks if b.kind == "table").rows
    assert [r[0].text for r in rows] == ["x̂_0", "x̂_1", "ξ̂_0", "ξ̂_1", "ξ̂_2"]
