"""The arm plant's step over a long free swing: T + V kept without friction, taken with it.

The rig is read from ``examples/two-link-arm.toml``'s ``[rig]`` table alone, so this test
does not depend on the controller tables of that spec.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from rftc.designer.rigs.arm import ArmRig
from rftc.designer.rigs.arm_model import kinetic_energy, potential_energy
from rftc.designer.rigs.registry import parse_rig
from rftc.designer.table import Table
from rftc.verification.plants.arm import arm_plant, open_loop

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"


def _rig(drop: tuple[str, ...] = ()) -> ArmRig:
    table = tomllib.loads(EXAMPLE.read_text())["rig"]
    for joint in table["joints"]:
        for key in drop:
            joint.pop(key, None)
    rig = parse_rig(Table(table, "rig"), 2, 3)
    assert isinstance(rig, ArmRig)
    return rig


def test_free_swing_keeps_its_energy_and_friction_takes_it():
    """No friction, no disturbance, no torque: T + V over 1 s (10 000 samples) stays within
    1e-9 of its start (RK4's error, not the model's); with the example's friction it falls."""
    rig = _rig(("viscous", "coulomb", "disturbance", "load"))
    start = (1.0, 0.0, -0.5, 0.0)
    t = np.arange(10_000) * 1e-4
    x = open_loop(arm_plant(rig, 1e-4, 4, start), t, np.zeros((t.size, 2)))
    arm = rig.true_arm().map(float)

    def energy(row: np.ndarray) -> float:
        q, qd = [row[0], row[2]], [row[1], row[3]]
        return float(kinetic_energy(q, qd, arm, math) + potential_energy(q, arm, math))

    e = np.array([energy(row) for row in x[::100]])
    assert np.abs(x[:, [1, 3]]).max() > 1  # it swings hard
    assert np.abs(e - e[0]).max() <= 1e-9 * abs(e[0])
    damped = open_loop(arm_plant(_rig(("disturbance", "load")), 1e-4, 4, start), t, np.zeros((t.size, 2)))
    assert energy(damped[-1]) < e[0] - 0.1 * abs(e[0])
