"""The arm plant against Pinocchio (a second method: spatial-algebra recursions, not a closed
form): crba's M, rnea's inverse dynamics and aba's forward dynamics at 60 random states per
arm (J = 1, 2, 3 by hand-picked parameters, 4 and 6 drawn at random), and the plant
kind's own rhs (friction, disturbance and load included) through aba.

Pinocchio is a test dependency (``pin`` in the test extras): its wheel has no CasADi
bindings, so its numbers are compared with the CasADi functions' numbers.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pinocchio as pin
import pytest

from rftc.designer.rigs.arm import MAX_JOINTS, ArmJoint, ArmRig
from rftc.designer.rigs.arm_model import ArmParams, Link
from rftc.designer.rigs.fields import Load, Reference, Sinusoid
from rftc.designer.rigs.sensors import IdealSensor
from rftc.verification.plants.arm import arm_functions, arm_plant, arm_values
from rftc.verification.plants.model import rhs_function

TOLERANCE = 1e-10
STATES = 60
ARMS = {
    "J1": ArmParams((Link(0.45, 0.2, 0.225, 0.003375, 0.001),), (9.81, 0.0)),
    "J2": ArmParams((Link(0.3, 0.6, 0.14, 0.0047, 0.002), Link(0.25, 0.4, 0.11, 0.0021, 0.0005)), (0.0, -9.81)),
    "J3": ArmParams(
        (Link(0.3, 0.5, 0.15, 0.004, 0.01), Link(0.25, 0.3, 0.1, 0.002, 0.0), Link(0.2, 0.2, 0.12, 0.001, 0.003)),
        (9.81, -2.0),
    ),
}


def pinocchio_arm(arm: ArmParams) -> tuple[pin.Model, pin.Data]:
    """The same arm built joint by joint: revolute about z, joint i + 1 at (l_i, 0, 0) of link i."""
    model = pin.Model()
    parent = 0
    for i, link in enumerate(arm.links):
        offset = np.array([arm.links[i - 1].length if i else 0.0, 0.0, 0.0])
        joint = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(np.eye(3), offset), f"joint{i}")
        # only the z inertia acts in the plane; x and y are given plausible values
        body = pin.Inertia(link.mass, np.array([link.com, 0.0, 0.0]), np.diag([link.inertia / 10, link.inertia, link.inertia]))
        model.appendBodyToJoint(joint, body, pin.SE3.Identity())
        parent = joint
    model.armature = np.array([link.armature for link in arm.links], dtype=float)
    model.gravity.linear = np.array([arm.gravity[0], arm.gravity[1], 0.0])
    return model, model.createData()


def _relative(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.abs(got - want).max() / np.abs(want).max())


def _states(j: int, seed: int) -> np.ndarray:
    """STATES rows of (q, q̇, q̈ or τ) drawn over the whole circle and brisk speeds."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (STATES, 3, j)) * np.array([np.pi, 6.0, 20.0])[:, None]


def agreement(arm: ArmParams, seed: int = 2026) -> dict[str, float]:
    """Max relative error of M, inverse dynamics and forward dynamics over the states."""
    model, data = pinocchio_arm(arm)
    f, a = arm_functions(arm.joints), np.array(arm_values(arm))
    worst = {"crba": 0.0, "rnea": 0.0, "aba": 0.0}
    for q, qd, w in _states(arm.joints, seed):
        m_pin = pin.crba(model, data, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T  # crba fills the upper triangle
        m = np.array(f.inertia(q, a))
        tau = m @ w + np.array(f.bias(q, qd, a)).ravel()
        worst["crba"] = max(worst["crba"], _relative(m, m_pin))
        worst["rnea"] = max(worst["rnea"], _relative(tau, pin.rnea(model, data, q, qd, w)))
        worst["aba"] = max(worst["aba"], _relative(np.array(f.forward(q, qd, w, a)).ravel(), pin.aba(model, data, q, qd, w)))
    return worst


@pytest.mark.parametrize("name", list(ARMS))
def test_crba_rnea_aba_agree_with_the_casadi_model(name):
    worst = agreement(ARMS[name])
    assert max(worst.values()) <= TOLERANCE, worst


@pytest.mark.parametrize("joints", [4, MAX_JOINTS])
def test_random_arms_up_to_the_most_joints_agree(joints):
    """Random lengths, masses, centres (0 allowed), inertias, armatures and gravity in the plane."""
    rng = np.random.default_rng(joints)
    links = tuple(Link(*rng.uniform([0.1, 0.1, 0.0, 1e-4, 0.0], [0.5, 1.0, 0.5, 1e-2, 1e-2])) for _ in range(joints))
    worst = agreement(ArmParams(links, tuple(rng.uniform(-10, 10, 2))))
    assert max(worst.values()) <= TOLERANCE, worst


def test_a_wrong_coupling_term_is_caught():
    """The comparison can fail: link 1's centre of mass 1e-6 m off is far outside the tolerance."""
    model, data = pinocchio_arm(ARMS["J2"])
    off = ArmParams((ARMS["J2"].links[0], Link(0.25, 0.4, 0.11 + 1e-6, 0.0021, 0.0005)), ARMS["J2"].gravity)
    q = np.array([0.3, 1.2])
    m_pin = pin.crba(model, data, q)
    m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
    assert _relative(np.array(arm_functions(2).inertia(q, arm_values(off))), m_pin) > 1e3 * TOLERANCE


def _rig(arm: ArmParams) -> ArmRig:
    waves = ((Sinusoid(Fraction(3, 100), Fraction(1, 2), Fraction(1, 5)),), (Sinusoid(Fraction(-1, 50), Fraction(4), Fraction(0)),))
    frictions = ((Fraction(1, 20), Fraction(1, 10)), (Fraction(1, 50), Fraction(3, 100)))
    joints = tuple(
        ArmJoint(
            Link(*(Fraction(v) for v in (k.length, k.mass, k.com, k.inertia, k.armature))),
            frictions[j][0],
            frictions[j][1],
            Fraction(1, 100),
            waves[j],
            Load(Fraction(1, 10), Fraction(1), Fraction(2)) if j == 1 else None,
            Reference(Fraction(5), Fraction(1)),
        )
        for j, k in enumerate(arm.links)
    )
    return ArmRig(joints, (Fraction(arm.gravity[0]), Fraction(arm.gravity[1])), Fraction(4, 5), Fraction(6), IdealSensor())


def test_the_plant_kinds_rhs_is_pinocchios_aba_with_friction_disturbance_and_load():
    """ẋ of the registered plant = aba(q, q̇, u + load + w(t) − b q̇ − F_c tanh(q̇/v_ε)) of the
    *true* arm (masses and inertias times the ratio 0.8), joint after joint in x."""
    rig = _rig(ARMS["J2"])
    plant = arm_plant(rig, 1e-4)
    true = ArmParams(tuple(Link(k.length, 0.8 * k.mass, k.com, 0.8 * k.inertia, 0.8 * k.armature) for k in ARMS["J2"].links), ARMS["J2"].gravity)
    model, data = pinocchio_arm(true)
    rhs = rhs_function(plant.model)
    worst = 0.0
    for q, qd, u in _states(2, 5):
        t, load = 1.3, np.array([0.0, 0.1])
        w = np.array([0.03 * np.sin(2 * np.pi * 0.5 * t + 0.2), -0.02 * np.sin(2 * np.pi * 4 * t)])
        friction = np.array([0.05, 0.02]) * qd + np.array([0.1, 0.03]) * np.tanh(qd / 0.01)
        x = np.array([q[0], qd[0], q[1], qd[1]])
        got = np.array(rhs(x, u, t, load, np.asarray(plant.params))).ravel()
        want = pin.aba(model, data, q, qd, u + load + w - friction)
        assert got[[0, 2]].tolist() == qd.tolist()
        worst = max(worst, _relative(got[[1, 3]], want))
    assert worst <= TOLERANCE
