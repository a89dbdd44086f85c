"""Plant kind ``arm``: the ``[rig]`` keys and their errors, the bundled two-link example's
numbers by hand, J = 1 as the single link's equation, the RK4 step against an independent
integrator, and J channels through the plant protocol without touching the single-channel kinds."""

from __future__ import annotations

import copy
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from spec_docs import example_doc, minimal_doc

from rftc import SpecError, parse_spec
from rftc.designer.joints import parse_any
from rftc.designer.rigs.arm import MAX_JOINTS, ArmRig
from rftc.designer.rigs.arm_model import inertia
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.kinds import plant_kind, rig_plant
from rftc.verification.plants.model import plant_functions, rhs_function
from rftc.verification.plants.sensors import noise_sequence

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"
JOINT = {"length": "0.45", "mass": "0.2", "reference": {"amplitude_deg": 5, "frequency": 1}}


def _doc(joints: list[dict] | None = None, **rig) -> dict:
    doc = minimal_doc(2, 3)
    doc["sampling"]["period"] = "1e-4"
    doc["rig"] = {"kind": "arm", "gravity": ["9.81", 0], "duration": 1, "joints": [copy.deepcopy(j) for j in joints or [JOINT, JOINT]], **rig}
    return doc


def _example() -> dict:
    return tomllib.loads(EXAMPLE.read_text())


def test_the_two_link_example_parses_with_the_numbers_derived_by_hand():
    """Link 0: a 0.25 kg, 0.30 m tube with a 0.15 kg motor at its tip; link 1: the paper's
    0.20 kg, 0.45 m rod. By hand: c_0 = (0.25·0.15 + 0.15·0.30)/0.40 = 0.20625 m,
    I_0 = 0.25·0.3²/12 + 0.25·0.05625² + 0.15·0.09375² = 0.003984375; at q = 0
    M_11 = m L²/3 = 0.0135, M_01 = M_11 + m_1 l_0 c_1 = 0.0135 + 0.2·0.3·0.225 = 0.027,
    M_00 = m_0 c_0² + I_0 + m_1 (l_0² + c_1² + 2 l_0 c_1) + I_1 = 0.0795."""
    rig = parse_any(_example()).rig
    assert isinstance(rig, ArmRig) and rig.channels == 2 and rig.inertia_ratio == Fraction(4, 5)
    link0, link1 = rig.nominal().links
    assert (
        link0.com == Fraction(25 * 15 + 15 * 30, 40 * 100)
        and link0.inertia
        == Fraction("0.25") * Fraction("0.09") / 12 + Fraction("0.25") * Fraction("0.05625") ** 2 + Fraction("0.15") * Fraction("0.09375") ** 2
    )
    assert (link1.com, link1.inertia) == (Fraction("0.225"), Fraction("0.2") * Fraction("0.45") ** 2 / 12)  # the defaults L/2, mL²/12
    m = inertia([Fraction(0), Fraction(0)], rig.nominal(), _ExactCos())
    assert m == [[Fraction("0.0795"), Fraction("0.027")], [Fraction("0.027"), Fraction("0.0135")]]
    # friction and disturbances in the single link's proportions to each joint's M_jj(0)
    for j, joint in enumerate(rig.joints):
        assert (joint.viscous, joint.coulomb) == (2 * m[j][j], 10 * m[j][j])
        assert [s.amplitude for s in joint.disturbance] == [5 * m[j][j], 2 * m[j][j]]
    assert rig.joints[0].load is None and rig.joints[1].load.value == 30 * m[1][1]
    assert rig.joints[0].reference.frequency != rig.joints[1].reference.frequency


class _ExactCos:
    """cos 0 = 1 and sin 0 = 0 exactly, so M(0) of exact parameters stays exact."""

    def sin(self, x):
        assert x == 0
        return 0

    def cos(self, x):
        assert x == 0
        return 1


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["rig"].pop("joints"), r"^rig\.joints: is required"),
        (lambda d: d["rig"].update(joints=[]), r"^rig\.joints: must list 1 to 6 joints"),
        (lambda d: d["rig"].update(joints=[JOINT] * (MAX_JOINTS + 1)), r"^rig\.joints: must list 1 to 6 joints"),
        (lambda d: d["rig"].update(gravity=["9.81"]), r"^rig\.gravity: must be \[g_x, g_y\]"),
        (lambda d: d["rig"].update(gravity=["9.81", "x"]), r"^rig\.gravity\[1\]: "),
        (lambda d: d["rig"].pop("gravity"), r"^rig\.gravity: is required"),
        (lambda d: d["rig"]["joints"][1].update(mass=0), r"^rig\.joints\[1\]\.mass: must be > 0"),
        (lambda d: d["rig"]["joints"][0].update(inertia=0), r"^rig\.joints\[0\]\.inertia: must be > 0"),
        (lambda d: d["rig"]["joints"][1].update(com="-0.1"), r"^rig\.joints\[1\]\.com: must be >= 0"),
        (lambda d: d["rig"]["joints"][1].update(viscous=-1), r"^rig\.joints\[1\]\.viscous: must be >= 0"),
        (lambda d: d["rig"]["joints"][1].update(link_mass=1), r"^rig\.joints\[1\]\.link_mass: is not a known key"),
        (lambda d: d["rig"]["joints"][0].pop("reference"), r"^rig\.joints\[0\]\.reference: is required"),
        (lambda d: d["rig"]["joints"][1].update(load={"torque": 1, "start": 2, "stop": 1}), r"^rig\.joints\[1\]\.load\.stop: must be later"),
        (lambda d: d["rig"].update(joints=[JOINT, 3]), r"^rig\.joints\[1\]: must be a table"),
        (lambda d: d["rig"].update(link_mass=1), r"^rig\.link_mass: is not a known key"),
        (lambda d: d["rig"].update(inertia_ratio=0), r"^rig\.inertia_ratio: must be > 0"),
    ],
)
def test_bad_arm_keys_name_the_field(change, message):
    doc = _doc()
    change(doc)
    with pytest.raises(SpecError, match=message):
        parse_spec(doc)


def test_the_arm_needs_order_2_and_disturbances_below_nyquist():
    doc = _doc()
    doc["plant"]["order"], doc["observer"]["iota"] = 3, "-2/13"
    with pytest.raises(SpecError, match=r"^plant\.order: must be 2 for the arm rig"):
        plant_kind(parse_spec(doc))
    fast = dict(JOINT, disturbance=[{"amplitude": 1, "frequency": 6000}])
    with pytest.raises(SpecError, match=r"^rig\.joints\[1\]\.disturbance\[0\]\.frequency: must be below the Nyquist"):
        plant_kind(parse_spec(_doc([JOINT, fast])))


def test_one_joint_is_the_single_links_equation_by_hand():
    """J = 1, gravity (g, 0): (0.8·m L²/3) q̈ = τ + load + w − b q̇ − 0.8·m g L/2 sin q − F_c tanh(q̇/v_ε)."""
    joint = dict(JOINT, viscous="0.027", coulomb="0.135", disturbance=[{"amplitude": "0.0675", "frequency": "0.5", "phase": "0.1"}])
    spec = parse_spec(_doc([joint], inertia_ratio="0.8"))
    plant = rig_plant(spec, 4)
    x, u, t, load = [0.3, -0.7], 0.05, 0.4, 0.02
    got = np.asarray(rhs_function(plant.model)(x, u, t, load, np.asarray(plant.params))).ravel()
    m, length, g = 0.2, 0.45, 9.81
    w = 0.0675 * math.sin(2 * math.pi * 0.5 * t + 0.1)
    torque = u + load + w - 0.027 * -0.7 - 0.8 * m * g * length / 2 * math.sin(0.3) - 0.135 * math.tanh(-0.7 / 5e-3)
    assert got == pytest.approx([-0.7, torque / (0.8 * m * length**2 / 3)], rel=1e-14)


def test_the_step_matches_an_independent_integrator_on_two_joints():
    """20 samples of the RK4 step (u, load held) against scipy's DOP853 on the plant's rhs."""
    rig = parse_any(_example()).rig
    ts = 1e-4
    plant = arm_plant(rig, ts, 4, (0.3, -0.5, -0.8, 1.5))
    rhs, p = rhs_function(plant.model), np.asarray(plant.params)
    u, load, t0 = np.array([0.2, -0.05]), np.array([0.0, 0.405]), 1.1

    def f(t, x):
        return np.asarray(rhs(x, u, t, load, p)).ravel()

    step = plant_functions(plant.model)[0]
    x = np.array(plant.x0)
    for k in range(20):
        x = np.asarray(step(x, u, t0 + k * ts, load, p)).ravel()
    sol = solve_ivp(f, (t0, t0 + 20 * ts), list(plant.x0), rtol=1e-13, atol=1e-15, method="DOP853")
    assert x == pytest.approx(sol.y[:, -1], rel=1e-11, abs=1e-14)
    assert np.abs(x - np.array(plant.x0)).max() > 1e-4  # it moved


def test_each_joint_reads_through_its_own_encoder():
    doc = _example()
    doc["rig"]["sensor"] = {"kind": "encoder", "bits": 8}
    plant = rig_plant(parse_any(doc), 4)
    quantum = 2 * math.pi / 256
    x = np.array([2.5 * quantum, 9.0, -0.3, 9.0])
    got = plant.outputs(x, np.zeros(2))
    assert got[0] == pytest.approx(3 * quantum) and abs(got[1] + 0.3) <= quantum / 2 and got[1] == pytest.approx(round(-0.3 / quantum) * quantum)
    assert plant.true_outputs(x[None, :]).tolist() == [[x[0], x[2]]]


def test_channels_of_every_kind_and_noise_per_channel():
    assert parse_spec(example_doc()).rig.channels == 1 and parse_spec(minimal_doc()).rig.channels == 1
    single = rig_plant(parse_spec(example_doc()), 4)
    assert single.model.channels == 1 and single.model.output_states == (0,)
    arm = rig_plant(parse_any(_example()), 4)
    assert arm.model.channels == 2 and arm.model.output_states == (0, 2) and arm.model.nx == 4
    noisy = parse_any(dict(_example(), rig=dict(_example()["rig"], sensor={"kind": "noise", "sigma": "1e-3", "seed": 4}))).rig.sensor
    one, two = noise_sequence(noisy, 10), noise_sequence(noisy, 10, 2)
    assert one.shape == (10,) and two.shape == (10, 2)
    assert one.tolist() == np.random.default_rng(4).standard_normal(10).tolist()
    assert two.ravel()[:10].tolist() == one.tolist()  # drawn row after row
    assert not np.allclose(two[:, 0], two[:, 1])


def test_the_single_channel_readings_of_the_arm_are_a_clear_error():
    from rftc.designer.joints import derive_joints, parse_any_text

    design = derive_joints(parse_any_text((Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml").read_text()))
    plant = arm_plant(design.spec.rig, float(design.spec.ts), 4)
    x = np.zeros(plant.model.nx)
    with pytest.raises(ValueError, match="2 channels"):
        plant.output(x)
    with pytest.raises(ValueError, match="2 channels"):
        plant.true_output(x[None, :])
    assert plant.outputs(x).shape == (2,) and plant.true_outputs(x[None, :]).shape == (1, 2)  # the channels' own methods
