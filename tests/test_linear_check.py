"""The python-control cross-check of the baseline, against two independent computations."""

from __future__ import annotations

import control as ct
import numpy as np
import paper_equations as pe
import pytest
from conftest import EXAMPLE

from rftc import derive, load_spec
from rftc.verification.linear_check import margins, plant, predicted_interval


@pytest.fixture(scope="module")
def baseline():
    return derive(load_spec(EXAMPLE)).baseline()


def _monodromy(design, f: float) -> np.ndarray:
    """One sample of the loop applied to each basis vector, from the paper's equations."""
    rig = design.spec.rig
    pd = ct.c2d(plant(rig, 1 / design.spec.psi0), float(design.spec.ts), "zoh")
    psi_hat = float(design.spec.psi0) / f
    n, N = design.n, design.N
    fl = lambda v: [float(a) for a in v]  # noqa: E731
    cols = []
    for j in range(2 + N):
        z = np.zeros(2 + N)
        z[j] = 1.0
        xp, xh = z[:2], list(z[2:])
        u = pe.law(xh, [0.0] * (n + 1), fl(design.c), fl(design.rho), psi_hat, n)
        xh_next = pe.observer_step(xh, float(xp[0]), u, fl(design.ell), fl(design.varrho), psi_hat, n, float(design.spec.ts), "euler")
        xp_next = pd.A @ xp + pd.B[:, 0] * u
        cols.append(np.concatenate([xp_next, xh_next]))
    return np.array(cols).T


@pytest.mark.parametrize("f", [0.5, 1.0, 3.0])
def test_closed_loop_poles_match_the_paper_equations(baseline, f):
    got = np.sort_complex(np.array(margins(baseline, baseline.spec.rig, f).poles))
    want = np.sort_complex(np.linalg.eigvals(_monodromy(baseline, f)))
    assert np.allclose(got, want, rtol=1e-6, atol=1e-9)


def test_eigenvalue_interval_agrees_with_frequency_domain_gain_margins(baseline):
    """f scales the loop gain alone (the observer's ψ̂0·u term cancels f), so the f at
    which the poles leave the unit circle must be the gain margins of the loop at f = 1."""
    interval = predicted_interval(baseline, baseline.spec.rig)
    low, high = margins(baseline, baseline.spec.rig, 1.0).gain_interval
    assert interval.low == pytest.approx(low, rel=2e-3)  # bisection stops at 1e-3
    assert interval.high == pytest.approx(high, rel=2e-3)
    assert interval.contains(1.0) and not interval.contains(interval.high * 1.01)
    assert margins(baseline, baseline.spec.rig, interval.high * 1.01).spectral_radius > 1
    assert margins(baseline, baseline.spec.rig, interval.high * 0.99).spectral_radius < 1


def test_only_the_linear_euler_baseline_is_modelled(baseline):
    with pytest.raises(ValueError):
        margins(derive(load_spec(EXAMPLE)), baseline.spec.rig, 1.0)
