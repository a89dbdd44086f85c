"""Plant models: exact chain sampling, the manipulator against an independent integrator,
parameters taken from the spec's rig, the encoder's rounding, the load schedule."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.integrate import solve_ivp

from rftc.designer.rigs.sensors import EncoderSensor
from rftc.designer.spec.model import load_spec
from rftc.verification.experiments import load_schedule, rig_plant
from rftc.verification.plants.chain import chain_plant
from rftc.verification.plants.manipulator import manipulator_plant
from rftc.verification.plants.model import plant_functions


def _step(plant, x, u, t, load=0.0):
    return np.asarray(plant_functions(plant.model)[0](x, u, t, load, np.asarray(plant.params))).ravel()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_chain_step_is_the_exact_solution(n):
    # x^(n) = ψu + ξ(t) with u held: x(t) is a polynomial, integrated n times by numpy.
    psi, u, t0, h = 2.0, 0.7, 0.3, 0.05
    coeffs = (1.0, -0.8, 0.3)
    x0 = (0.2, -0.5, 0.4)[:n]
    plant = chain_plant(n, h, psi, coeffs, x0)
    # x^(n)(s) as a polynomial of s = t − t0, then integrate n times with x^(i)(0) = x0[i].
    forcing = P.polyadd([psi * u], _shift(coeffs, t0))
    polys = [forcing]
    for i in reversed(range(n)):
        polys.insert(0, P.polyint(polys[0], k=[x0[i]]))
    exact = [P.polyval(h, p) for p in polys[:n]]
    assert _step(plant, x0, u, t0) == pytest.approx(exact, rel=1e-13, abs=1e-15)


def _shift(coeffs, t0):
    """Coefficients in s of Σ a_i (t0 + s)^i."""
    out = np.zeros(len(coeffs))
    for i, a in enumerate(coeffs):
        out = P.polyadd(out, a * P.polypow([t0, 1.0], i))
    return out


def test_manipulator_matches_an_independent_integrator(example_path):
    # scipy's adaptive RK45 at tight tolerances on the same model written out by hand.
    spec = load_spec(example_path)
    rig, m0 = spec.rig, 1 / spec.psi0
    mass = float(rig.inertia_ratio * m0)
    kg = 3 * float(rig.gravity) * float(m0) / (2 * float(rig.link_length))  # m g L/(2 N_g), N_g = mL²/(3 M0)

    def w(t):
        return sum(float(s.amplitude) * math.sin(2 * math.pi * float(s.frequency) * t + float(s.phase)) for s in rig.disturbance)

    tau, load = 2e-4, 3e-5

    def rhs(t, x):
        q, qd = x
        acc = (tau + load + w(t) - float(rig.viscous) * qd - kg * math.sin(q) - float(rig.coulomb) * math.tanh(qd / float(rig.coulomb_velocity))) / mass
        return [qd, acc]

    ts, t = float(spec.ts), 0.7
    sol = solve_ivp(rhs, (t, t + 50 * ts), [0.1, 0.0], rtol=1e-13, atol=1e-15, method="DOP853")
    errors = []
    for substeps in (4, 8):
        plant = rig_plant(spec, substeps)
        x = np.array([0.1, 0.0])
        for k in range(50):
            x = _step(plant, x, tau, t + k * ts, load)
        errors.append(np.abs(x - sol.y[:, -1]).max())
    assert x == pytest.approx(sol.y[:, -1], rel=1e-8)
    # Classic RK4 is fourth order: halving the step divides the error by ~16.
    assert errors[1] < errors[0] / 8


def test_parameters_come_from_the_rig(example_path):
    # Holding τ = K_g·sin(q) with no disturbance keeps the link at rest; K_g from the formula.
    spec = load_spec(example_path)
    rig = dataclasses.replace(spec.rig, disturbance=(), inertia_ratio=Fraction(3, 2), coulomb=Fraction(0))
    m0 = 1 / spec.psi0
    kg = 3 * float(rig.gravity) * float(m0) / (2 * float(rig.link_length))
    plant = manipulator_plant(rig, m0, spec.ts)
    q = 0.3
    x = _step(plant, [q, 0.0], kg * math.sin(q), 0.0)
    assert x == pytest.approx([q, 0.0], abs=1e-15)
    assert plant.params[1] == pytest.approx(1.5 * float(m0))  # M = γ·M0 with the rig's γ
    x = _step(plant, [q, 0.0], 0.0, 0.0)
    assert x[1] == pytest.approx(-kg * math.sin(q) / (1.5 * float(m0)) * float(spec.ts), rel=1e-3)


def test_encoder_rounds_to_the_nearest_count_ties_up(example_path):
    spec = load_spec(example_path)
    rig = dataclasses.replace(spec.rig, sensor=EncoderSensor(10))
    plant = manipulator_plant(rig, 1 / spec.psi0, spec.ts)
    quantum = 2 * math.pi / 1024
    for q in (0.3, -0.3, 1e-5, 2.2):
        y = plant.output(np.array([q, 0.0]))
        assert abs(y - q) <= quantum / 2 and y / quantum == pytest.approx(round(y / quantum), abs=1e-9)
    assert plant.output(np.array([2.5 * quantum, 0.0])) == pytest.approx(3 * quantum)
    assert plant.output(np.array([-2.5 * quantum, 0.0])) == pytest.approx(-2 * quantum)
    ideal = manipulator_plant(spec.rig, 1 / spec.psi0, spec.ts)
    assert ideal.output(np.array([0.3, 0.0])) == 0.3


def test_load_is_on_for_start_le_t_lt_stop(example_path):
    spec = load_spec(example_path)  # load on [3, 4.5) s at Ts = 1e-4
    load = load_schedule(spec.rig, spec.ts, 60000)
    on = np.nonzero(load)[0]
    assert on[0] == 30000 and on[-1] == 44999 and on.size == 15000
    assert load[30000] == float(spec.rig.load.value)
