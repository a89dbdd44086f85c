"""Multi-joint spec documents and a small two-link arm for the tests."""

from __future__ import annotations

import copy
import dataclasses
from fractions import Fraction as F

from rftc.designer.joints import Inertia, JointsDesign, derive_joints, parse_joints_spec
from rftc.designer.rigs.arm_model import ArmParams, Link

#: a two-link arm of round numbers (m, kg, kg·m²), arm hanging under gravity along −y
ARM = ArmParams(
    (Link(F(1, 2), F(1), F(1, 4), F(1, 50), F(1, 100)), Link(F(2, 5), F(1, 2), F(1, 5), F(1, 100))),
    (F(0), F(-981, 100)),
)

BASE = {
    "name": "arm",
    "plant": {"order": 2, "joints": 2, "inertia": [["1/4", "1/20"], ["1/20", "3/100"]]},
    "disturbance": {"order": 3},
    "controller": {"rho": "7/10", "poles": {"bandwidth": 60}, "u_min": -50, "u_max": 50},
    # no innovation limit (the default would be 1 without a [rig]): these tests plant faults
    # and outliers into the plain multi-joint step; test_joints_outliers sets limits itself
    "observer": {"iota": "-2/15", "poles": {"bandwidth": 120}, "innovation_limit": False},
    "sampling": {"period": "1e-4"},
    "joint": {"1": {"controller": {"poles": {"bandwidth": 40}}}},
}


def doc(**changes: object) -> dict:
    """BASE with top-level sections replaced."""
    out = copy.deepcopy(BASE)
    out.update(copy.deepcopy(changes))
    return out


def design(
    inertia: str = "matrix", scheme: str = "euler", scalar: str = "double", d: dict | None = None, limit: int | None = None, pow: str = "libm"
) -> JointsDesign:
    """The BASE design with M0 = the matrix, its diagonal, or the model of ARM; ``limit``
    replaces the torque bounds ±50 N·m; ``pow`` is codegen.pow."""
    data = copy.deepcopy(d or BASE)
    if limit is not None:
        data["controller"] = {**data["controller"], "u_min": -limit, "u_max": limit}
    data["codegen"] = {"scheme": scheme, "scalar": scalar, "pow": pow}
    spec = parse_joints_spec(data)
    if inertia == "diagonal":
        m = spec.inertia.matrix
        assert m is not None
        spec = spec.with_inertia(Inertia("diagonal", tuple(tuple(m[i][j] if i == j else F(0) for j in range(2)) for i in range(2))))
    elif inertia == "model":
        spec = dataclasses.replace(spec, inertia=Inertia("model", None), model=ARM)
    return derive_joints(spec)
