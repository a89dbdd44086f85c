from __future__ import annotations

from fractions import Fraction as F

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rftc.designer.errors import SpecError
from rftc.designer.powers import controller_powers, iota_conditions, observer_powers, recursion_conditions, require

_rho = st.fractions(min_value=F(1, 100), max_value=1, max_denominator=100).filter(lambda v: v > 0)


@settings(max_examples=200, deadline=None)
@given(_rho, st.integers(1, 8))
def test_recursion_satisfies_eq7_exactly(rho, n):
    rhos = controller_powers(rho, n)
    chain = {i + 1: r for i, r in enumerate(rhos)} | {n + 1: F(1)}
    assert chain[n] == rho
    for i in range(n, 1, -1):
        assert chain[i - 1] * (2 * chain[i + 1] - chain[i]) == chain[i] * chain[i + 1]
    # Independent closed form: 1/ρ_i is arithmetic, 1/ρ_i = 1 + (n + 1 − i)(1/ρ − 1).
    for i in range(1, n + 1):
        assert 1 / chain[i] == 1 + (n + 1 - i) * (1 / rho - 1)
    assert all(c.holds for c in recursion_conditions(rhos))


def test_n1_gives_rho():
    assert controller_powers(F(7, 10), 1) == (F(7, 10),)


@pytest.mark.parametrize(
    ("iota", "N", "ok"),
    [
        (F(-2, 15), 5, True),
        (F(0), 5, True),
        (F(-1, 5), 5, False),  # the open bound itself
        (F(-1, 4), 5, False),
        (F(1, 15), 5, False),
        (F(-1, 7), 5, False),  # p odd
        (F(-2, 16), 5, False),  # reduces to -1/8: p odd
        (F(-4, 22), 5, True),  # reduces to -2/11
    ],
)
def test_iota_rules(iota, N, ok):
    conditions = iota_conditions(iota, N, relax_parity=False)
    assert all(c.holds for c in conditions) == ok
    if not ok:
        with pytest.raises(SpecError, match=r"^observer\.iota: "):
            require(conditions)


def test_relax_parity_waives_only_parity():
    assert all(c.holds for c in iota_conditions(F(-1, 7), 5, relax_parity=True))
    assert not all(c.holds for c in iota_conditions(F(-1, 4), 5, relax_parity=True))


@given(st.integers(1, 20))
def test_observer_powers_lie_in_0_1(N):
    iota = F(-2, 2 * N + 1)
    assert all(0 < p < 1 for p in observer_powers(iota, N))
