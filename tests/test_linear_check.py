"""The python-control cross-check of the baseline, against independent computations:
the plant linearised by hand from DESIGN.md §4, and one sample of the loop from the
paper's equations."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import paper_equations as pe
import pytest
from conftest import EXAMPLE

from rftc import derive, load_spec
from rftc.verification.experiments import rig_plant
from rftc.verification.studies.linear_check import linear_plant, margins, predicted_interval


@pytest.fixture(scope="module")
def baseline():
    return derive(load_spec(EXAMPLE)).baseline()


def _hand_plant(spec) -> ct.StateSpace:
    """M·q̈ + b·q̇ + K_g·q = τ about q = 0 while moving (tanh saturated: no Coulomb slope)."""
    rig, m0 = spec.rig, 1 / spec.psi0
    mass = float(rig.inertia_ratio * m0)
    stiffness = float(rig.gravity) * float(rig.link_mass) * float(rig.link_length) / 2 / float(rig.link_mass * rig.link_length**2 / 3 / m0)
    a = np.array([[0.0, 1.0], [-stiffness / mass, -float(rig.viscous) / mass]])
    return ct.ss(a, [[0.0], [1.0 / mass]], [[1.0, 0.0]], [[0.0]])


def test_jacobian_plant_is_the_hand_linearisation(baseline):
    got, want = linear_plant(baseline.spec), _hand_plant(baseline.spec)
    for name in "ABCD":
        assert np.allclose(getattr(got, name), getattr(want, name), rtol=1e-12, atol=0), name


def _monodromy(design, f: float) -> np.ndarray:
    """One sample of the loop applied to each basis vector, from the paper's equations."""
    pd = ct.c2d(_hand_plant(design.spec), float(design.spec.ts), "zoh")
    psi_hat = float(design.spec.psi0) / f
    n, N = design.n, design.N
    fl = lambda v: [float(a) for a in v]  # noqa: E731
    cols = []
    for j in range(2 + N):
        z = np.zeros(2 + N)
        z[j] = 1.0
        xp, xh = z[:2], list(z[2:])
        u = pe.law(xh, [0.0] * (n + 1), fl(design.c), fl(design.rho), psi_hat, n)
        scheme = design.spec.codegen.scheme
        xh_next = pe.observer_step(xh, float(xp[0]), u, fl(design.ell), fl(design.varrho), psi_hat, n, float(design.spec.ts), scheme)
        xp_next = pd.A @ xp + pd.B[:, 0] * u
        cols.append(np.concatenate([xp_next, xh_next]))
    return np.array(cols).T


@pytest.mark.parametrize("scheme", ["euler", "rk4"])
@pytest.mark.parametrize("f", [0.5, 1.0, 3.0])
def test_closed_loop_poles_match_the_paper_equations(baseline, f, scheme):
    design = derive(dataclasses.replace(baseline.spec, codegen=dataclasses.replace(baseline.spec.codegen, scheme=scheme)))
    got = np.sort_complex(np.array(margins(design, f).poles))
    want = np.sort_complex(np.linalg.eigvals(_monodromy(design, f)))
    assert np.allclose(got, want, rtol=1e-6, atol=1e-9)


def test_eigenvalue_interval_agrees_with_frequency_domain_gain_margins(baseline):
    """f scales the loop gain alone (the observer's ψ̂0·u term cancels f), so the f at
    which the poles leave the unit circle must be the gain margins of the loop at f = 1."""
    interval = predicted_interval(baseline)
    low, high = margins(baseline, 1.0).gain_interval
    assert interval.low == pytest.approx(low, rel=2e-3)  # bisection stops at 1e-3
    assert interval.high == pytest.approx(high, rel=2e-3)
    assert interval.contains(1.0) and not interval.contains(interval.high * 1.01)
    assert margins(baseline, interval.high * 1.01).spectral_radius > 1
    assert margins(baseline, interval.high * 0.99).spectral_radius < 1


def test_the_readme_prediction_for_the_bundled_baseline(baseline):
    """README: python-control predicts (0.445, 2.33), computed with the hand-built matrices the jacobians replaced."""
    interval = predicted_interval(baseline)
    assert f"{interval.low:.3g}" == "0.445" and f"{interval.high:.3g}" == "2.33"


def test_manipulator_jacobian_matches_a_finite_difference(baseline):
    """∂f/∂(x, u) of the CasADi model at a state off the operating point, by central differences."""
    from rftc.verification.plants.model import linearise, rhs_function

    plant = rig_plant(baseline.spec)
    x0, u0, t0 = np.array([0.3, 0.02]), 1e-4, 0.37
    a, b, _c, _d = linearise(plant, x0, u0, t0)
    f = rhs_function(plant.model)

    def rhs(x, u):
        return np.asarray(f(x, u, t0, 0.0, np.asarray(plant.params))).ravel()

    for j, h in enumerate((1e-6, 1e-6)):
        dx = np.zeros(2)
        dx[j] = h
        assert np.allclose(a[:, j], (rhs(x0 + dx, u0) - rhs(x0 - dx, u0)) / (2 * h), rtol=1e-6, atol=1e-9 * np.abs(a).max()), j
    assert np.allclose(b[:, 0], (rhs(x0, u0 + 1e-9) - rhs(x0, u0 - 1e-9)) / 2e-9, rtol=1e-6)


def test_only_the_linear_baseline_is_modelled(baseline):
    with pytest.raises(ValueError):
        margins(derive(load_spec(EXAMPLE)), 1.0)


def test_batched_frequency_response_is_python_controls_bit_for_bit(baseline):
    from rftc.verification.studies.linear_check import _loop, frequency_response

    plant, ctrl = _loop(baseline, 1.0)
    loop = ctrl * plant
    ts = float(baseline.spec.ts)
    omega = np.geomspace(1e-2, np.pi / ts * 0.999, 500)
    expected = np.squeeze(loop.frequency_response(omega).complex)
    assert np.array_equal(frequency_response(loop, omega, ts), expected)
