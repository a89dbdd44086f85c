"""On the exact chain (Assumption 1 holds), the observers converge to a discretisation floor.

Why these thresholds:
- The plant is sampled exactly and ξ is a polynomial of degree m−1, so the continuous-time
  observer would reach zero error; whatever remains must be discretisation error and
  must shrink with Ts. Halving Ts must divide every component's floor by at least
  1/0.6 (forward Euler is first order, ratio 0.5, measured 0.01-0.50 for the finite-time
  observer); 0.6 leaves room for the floor being the max of a chattering signal over a
  finite window. Floors below 1e-10 (relative) are round-off and cannot shrink.
  A biased observer (wrong power, sign or ψ0) has a floor that does not shrink.
- "Reaches and stays": after the settling time every component stays within 2x its
  floor (measured over the last 1 s of 4 s) for good. The finite-time observer must get
  there within 0.5 s = 20 time constants of its poles at −40; the linear GPIO, which
  converges exponentially to a far lower floor for x̂_0, within 1.5 s.
The settling times of both are printed (pytest -s) and compared in the README; no
ranking is asserted, since the two settle to different floors.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from rftc.designer.design import derive
from rftc.verification.studies.chain import chain_run, chain_spec, common_settling, finite_time_and_linear

TS = (Fraction(1, 2000), Fraction(1, 4000))
SHRINK = 0.6
ROUND_OFF = 1e-10
SETTLE_FT, SETTLE_LINEAR = 0.5, 1.5
ORDERS = [(n, m) for n in (1, 2, 3) for m in (1, 2, 3)]


@pytest.fixture(scope="module")
def runs():
    return {(n, m): [finite_time_and_linear(n, m, ts) for ts in TS] for n, m in ORDERS}


def _shrinks(coarse: np.ndarray, fine: np.ndarray) -> list[int]:
    """Components whose floor did not shrink enough (excluding round-off floors)."""
    return [j for j, (a, b) in enumerate(zip(coarse, fine)) if a > ROUND_OFF and b > SHRINK * a]


@pytest.mark.slow
@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_finite_time_observer_reaches_and_keeps_its_discretisation_floor(n, m, runs):
    (ft_coarse, lin_coarse), (ft_fine, lin_fine) = runs[n, m]
    for run in (ft_coarse, ft_fine):
        assert np.isfinite(run.error).all()
        assert run.settle_time <= SETTLE_FT, f"settled at {run.settle_time} s"
        after = run.t >= run.settle_time
        assert (run.error[after] <= 2 * run.floor).all()
    assert _shrinks(ft_coarse.floor, ft_fine.floor) == [], (ft_coarse.floor, ft_fine.floor)
    common = common_settling(ft_fine, lin_fine)
    print(
        f"\nn={n} m={m} Ts={float(TS[1]):g}: settle FT {ft_fine.settle_time:.3f} s, GPIO {lin_fine.settle_time:.3f} s; "
        f"to a common level FT {common[0]:.3f} s, GPIO {common[1]:.3f} s; "
        f"worst floor FT {ft_fine.floor.max():.1e}, GPIO {lin_fine.floor.max():.1e}"
    )


@pytest.mark.slow
@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_linear_gpio_reaches_and_keeps_its_floor(n, m, runs):
    (_, coarse), (_, fine) = runs[n, m]
    for run in (coarse, fine):
        assert np.isfinite(run.error).all() and run.settle_time <= SETTLE_LINEAR
    assert _shrinks(coarse.floor, fine.floor) == [], (coarse.floor, fine.floor)


def test_a_biased_observer_is_caught():
    # The same check on a plant whose input gain differs from ψ0 (Assumption 1 broken by a
    # term Δψ·u that is not a polynomial): the floor of ξ̂_0 no longer shrinks with Ts.
    floors = [chain_run(derive(chain_spec(2, 1, ts)), psi_factor=1.2).floor for ts in TS]
    assert _shrinks(floors[0], floors[1]) != []
