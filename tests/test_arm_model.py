"""designer/rigs/arm_model.py on its own: hand-derived one- and two-link formulas, SPD inertia,
the passivity property (Ṁ − 2C skew, Ṁ by CasADi's own differentiation, not the module's
derivative) and the power balance dE/dt = q̇·τ, and every backend giving the same numbers."""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import sympy

from rftc.designer.rigs.arm_model import (
    ArmParams,
    Link,
    coriolis,
    coriolis_matrix,
    forward_dynamics,
    gravity,
    inertia,
    kinetic_energy,
    potential_energy,
    solve_spd,
)

#: a three-link arm with every term nonzero: gravity off both axes, armature on two joints
ARM3 = ArmParams(
    (Link(0.3, 0.5, 0.15, 0.004, 0.01), Link(0.25, 0.3, 0.1, 0.002, 0.0), Link(0.2, 0.2, 0.12, 0.001, 0.003)),
    (9.81, -2.0),
)
#: uniform rods, no armature: the textbook two-link arm
L1, L2, M1, M2 = 0.3, 0.25, 0.6, 0.4
ARM2 = ArmParams((Link(L1, M1, L1 / 2, M1 * L1**2 / 12), Link(L2, M2, L2 / 2, M2 * L2**2 / 12)), (0.0, -9.81))


def _states(j: int, count: int = 50, seed: int = 7) -> list[tuple[list[float], list[float]]]:
    rng = np.random.default_rng(seed)
    return [(list(rng.uniform(-math.pi, math.pi, j)), list(rng.uniform(-4, 4, j))) for _ in range(count)]


def test_one_link_is_the_pendulum_by_hand():
    """A uniform rod of 0.2 kg, 0.45 m about its end: M = mL²/3 + a, G = m·g·L/2·sin q, no Coriolis."""
    m, length, g, arm = 0.2, 0.45, 9.81, 1e-3
    p = ArmParams((Link(length, m, length / 2, m * length**2 / 12, arm),), (g, 0.0))
    q, qd = [0.7], [2.5]
    assert inertia(q, p, math)[0][0] == pytest.approx(m * length**2 / 3 + arm, rel=1e-15)
    assert gravity(q, p, math)[0] == pytest.approx(m * g * length / 2 * math.sin(0.7), rel=1e-15)
    assert coriolis(q, qd, p, math) == [0]
    # held horizontal at q = 0 by gravity (0, −g): the full static torque m·g·L/2
    assert gravity([0.0], ArmParams(p.links, (0.0, -g)), math)[0] == pytest.approx(m * g * length / 2, rel=1e-15)


def test_two_links_match_the_textbook_formulas():
    """Spong, Hutchinson & Vidyasagar, §7.4 (planar elbow): written out here by hand."""
    c1, c2, i1, i2 = L1 / 2, L2 / 2, M1 * L1**2 / 12, M2 * L2**2 / 12
    for q, qd in _states(2, 10):
        cq2, h = math.cos(q[1]), M2 * L1 * c2 * math.sin(q[1])
        d11 = M1 * c1**2 + M2 * (L1**2 + c2**2 + 2 * L1 * c2 * cq2) + i1 + i2
        d12 = M2 * (c2**2 + L1 * c2 * cq2) + i2
        d22 = M2 * c2**2 + i2
        assert np.array(inertia(q, ARM2, math)) == pytest.approx(np.array([[d11, d12], [d12, d22]]), rel=1e-14)
        cqd = [-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2]
        assert coriolis(q, qd, ARM2, math) == pytest.approx(cqd, rel=1e-13, abs=1e-15)
        g = 9.81  # gravity (0, −g): heights y = c1 sin θ1, l1 sin θ1 + c2 sin θ12
        g1 = (M1 * c1 + M2 * L1) * g * math.cos(q[0]) + M2 * c2 * g * math.cos(q[0] + q[1])
        assert gravity(q, ARM2, math) == pytest.approx([g1, M2 * c2 * g * math.cos(q[0] + q[1])], rel=1e-14)


@pytest.mark.parametrize("arm", [ARM2, ARM3], ids=["J2", "J3"])
def test_inertia_is_symmetric_positive_definite(arm):
    for q, _ in _states(arm.joints):
        m = np.array(inertia(q, arm, math))
        assert (m == m.T).all() and np.linalg.eigvalsh(m).min() > 0


def _casadi(arm: ArmParams):
    q, qd = ca.SX.sym("q", arm.joints), ca.SX.sym("qd", arm.joints)
    ql, qdl = [q[i] for i in range(arm.joints)], [qd[i] for i in range(arm.joints)]
    return q, qd, ql, qdl


@pytest.mark.parametrize("arm", [ARM2, ARM3], ids=["J2", "J3"])
def test_mdot_minus_2c_is_skew_symmetric(arm):
    """Ṁ = Σ ∂M/∂q_i q̇_i by CasADi's differentiation of inertia(), against coriolis_matrix()."""
    q, qd, ql, qdl = _casadi(arm)
    m = ca.vertcat(*[ca.horzcat(*row) for row in inertia(ql, arm, ca)])
    mdot = ca.reshape(ca.jtimes(ca.vec(m), q, qd), arm.joints, arm.joints)
    c = ca.vertcat(*[ca.horzcat(*row) for row in coriolis_matrix(ql, qdl, arm, ca)])
    f = ca.Function("f", [q, qd], [mdot - 2 * c, c @ qd - ca.vertcat(*coriolis(ql, qdl, arm, ca))])
    largest = 0.0
    for qv, qdv in _states(arm.joints):
        skew, diff = (np.array(v) for v in f(qv, qdv))
        assert np.abs(skew + skew.T).max() < 1e-13
        assert np.abs(diff).max() < 1e-13  # coriolis() is C(q, q̇)·q̇
        largest = max(largest, np.abs(skew).max())
    assert largest > 1e-2  # skew, and not trivially zero


@pytest.mark.parametrize("arm", [ARM2, ARM3], ids=["J2", "J3"])
def test_energy_rate_is_the_power_of_the_torques(arm):
    """d/dt (T + V) = q̇·τ along q̈ = forward_dynamics(τ): T and V differentiated by CasADi."""
    q, qd, ql, qdl = _casadi(arm)
    tau = ca.SX.sym("tau", arm.joints)
    qdd = ca.vertcat(*forward_dynamics(ql, qdl, [tau[i] for i in range(arm.joints)], arm, ca))
    energy = kinetic_energy(ql, qdl, arm, ca) + potential_energy(ql, arm, ca)
    rate = ca.jtimes(energy, q, qd) + ca.jtimes(energy, qd, qdd)
    f = ca.Function("f", [q, qd, tau], [rate, ca.dot(qd, tau)])
    rng = np.random.default_rng(3)
    for qv, qdv in _states(arm.joints):
        tv = rng.uniform(-2, 2, arm.joints)
        got, power = (float(v) for v in f(qv, qdv, tv))
        assert got == pytest.approx(power, rel=1e-11, abs=1e-12)


def test_backends_agree_and_exact_parameters_stay_exact():
    q, qd = [0.4, -1.1, 2.0], [0.5, 1.5, -2.5]
    floats = np.array(inertia(q, ARM3, math))
    assert np.array(inertia([np.float64(v) for v in q], ARM3, np)) == pytest.approx(floats, rel=1e-15)
    sym = sympy.symbols("q0:3")
    exprs = inertia(list(sym), ARM3, sympy)
    assert np.array([[float(sympy.sympify(e).subs(dict(zip(sym, q)))) for e in row] for row in exprs]) == pytest.approx(floats, rel=1e-14)
    assert sympy.sympify(exprs[2][2]).free_symbols == set()  # the last joint's own inertia does not depend on q
    assert exprs[0][1].free_symbols == set(sym[1:])  # the base's coupling does not depend on q0
    exact = ArmParams((Link(Fraction(3, 10), Fraction(1, 2), Fraction(3, 20), Fraction(1, 100)),), (Fraction(981, 100), 0))
    assert inertia([0], exact, math)[0][0] == Fraction(1, 2) * Fraction(9, 400) + Fraction(1, 100)
    assert coriolis(q, qd, ARM3, math) == pytest.approx(
        [float(sympy.sympify(e).subs(dict(zip(sym, q)))) for e in coriolis(list(sym), qd, ARM3, sympy)], rel=1e-13
    )


def test_solve_spd_against_numpy():
    rng = np.random.default_rng(11)
    for j in (1, 2, 3, 5):
        a = rng.standard_normal((j, j))
        m = a @ a.T + j * np.eye(j)
        b = rng.standard_normal(j)
        assert solve_spd(m.tolist(), b.tolist()) == pytest.approx(np.linalg.solve(m, b), rel=1e-12, abs=1e-14)


def test_wrong_number_of_joints_is_refused():
    with pytest.raises(ValueError, match="expected 3 joint values, got 2"):
        inertia([0.0, 0.0], ARM3, math)
