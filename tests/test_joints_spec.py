"""The multi-joint spec form: per-joint rules, errors that name the joint, M0's forms."""

from __future__ import annotations

import copy
import tomllib
from fractions import Fraction as F
from pathlib import Path

import pytest
from joint_docs import BASE, doc

from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsSpec, derive_joints, is_joints_document, load_any_spec, parse_joints_spec
from rftc.designer.spec.model import parse_spec


def error_of(data: dict) -> SpecError:
    with pytest.raises(SpecError) as info:
        derive_joints(parse_joints_spec(data))
    return info.value


def test_shared_sections_and_overrides_make_each_joint():
    spec = parse_joints_spec(copy.deepcopy(BASE))
    d = derive_joints(spec)
    assert spec.J == 2 and spec.inertia.kind == "matrix"
    # joint 0: ω_c = 60 -> c = (3600, 120); joint 1 overrides the controller poles: ω_c = 40
    assert d.joints[0].c == (3600, 120) and d.joints[1].c == (1600, 80)
    # the rest of the controller section is shared: ρ and the torque bounds
    assert d.joints[1].spec.controller.rho == F(7, 10) and d.joints[1].spec.controller.u_max == 50
    # unit input gain: the law's output is an acceleration, M0 scales it
    assert all(j.psi0 == 1 for j in spec.joints)


def test_an_override_of_poles_by_gains_replaces_the_shared_poles():
    data = doc(joint={"0": {"controller": {"gains": [100, 20]}}})
    d = derive_joints(parse_joints_spec(data))
    assert d.joints[0].c == (100, 20) and d.joints[1].c == (3600, 120)


def test_the_disturbance_order_may_differ_per_joint():
    data = doc(joint={"1": {"disturbance": {"order": 1}, "observer": {"iota": "-2/7"}}})
    d = derive_joints(parse_joints_spec(data))
    assert (d.joints[0].N, d.joints[1].N) == (5, 3)


@pytest.mark.parametrize(
    "joint, field",
    [
        ({"1": {"observer": {"iota": "-1/4"}}}, "joint[1].observer.iota"),  # outside (-1/5, 0)
        ({"1": {"observer": {"poles": [-1, -2]}}}, "joint[1].observer.poles"),  # 2 poles for N = 5
        ({"0": {"controller": {"rho": "3/2"}}}, "joint[0].controller.rho"),
        ({"1": {"controller": {"u_min": 60}}}, "joint[1].controller.u_max"),  # u_min >= u_max
        ({"1": {"controller": {"typo": 1}}}, "joint[1].controller.typo"),
        ({"2": {"controller": {"rho": "1/2"}}}, "joint.2"),  # only joints 0..J-1
        ({"1": {"plant": {"order": 3}}}, "joint.1.plant"),  # n is shared: M0 couples q''
    ],
)
def test_errors_name_the_joint(joint, field):
    assert error_of(doc(joint=joint)).field == field


def test_a_rule_of_the_shared_section_fails_at_the_first_joint():
    data = doc(observer={"iota": "-2/15", "poles": [-1, -2, -3]})
    assert error_of(data).field == "joint[0].observer.poles"


def test_a_shared_iota_valid_for_one_joint_only_names_the_other():
    # ι = -2/15 lies in (-1/N, 0) for joint 0's N = 5, not for joint 1's N = 8 (-1/8 > -2/15)
    data = doc(joint={"1": {"disturbance": {"order": 6}}})
    assert error_of(data).field == "joint[1].observer.iota"


@pytest.mark.parametrize(
    "inertia, field, words",
    [
        ([["1", "2"], ["3", "4"]], "plant.inertia[1][0]", "symmetric"),
        ([["1", "2"], ["2", "1"]], "plant.inertia", "positive definite"),  # eigenvalues 3, -1
        (["1", "-1"], "plant.inertia[1]", "> 0"),
        (["1", "2", "3"], "plant.inertia", "a list of 2"),
        ("modell", "plant.inertia", '"model"'),
        ([["1", "x"], ["0", "1"]], "plant.inertia[0][1]", ""),
    ],
)
def test_inertia_rules(inertia, field, words):
    data = doc(plant={"order": 2, "joints": 2, "inertia": inertia})
    e = error_of(data)
    assert e.field == field and words in str(e)


def test_model_inertia_needs_an_arm_rig():
    e = error_of(doc(plant={"order": 2, "joints": 2, "inertia": "model"}))
    assert e.field == "plant.inertia" and "arm" in e.rule


def test_input_gain_is_refused_beside_joints():
    e = error_of(doc(plant={"order": 2, "joints": 2, "inertia": ["1", "1"], "input_gain": 5}))
    assert e.field == "plant.input_gain"


def test_tunable_gains_are_every_joints():
    spec = parse_joints_spec(doc(codegen={"tunable": ["observer.bandwidth"]}))
    assert [j.codegen.tunable for j in spec.joints] == [("observer.bandwidth",), ("observer.bandwidth",)]


def test_the_implicit_scheme_is_every_joints():
    spec = parse_joints_spec(doc(codegen={"scheme": "implicit"}))
    assert [j.codegen.scheme for j in spec.joints] == ["implicit", "implicit"]


def test_diagonal_and_matrix_forms_hold_exact_numbers():
    spec = parse_joints_spec(doc(plant={"order": 2, "joints": 2, "inertia": ["1/4", "3/100"]}))
    assert spec.inertia.kind == "diagonal" and spec.inertia.matrix == ((F(1, 4), 0), (0, F(3, 100)))
    full = parse_joints_spec(copy.deepcopy(BASE)).inertia
    inv = full.inverse()
    # M·M⁻¹ = I exactly (Fractions): the inverse the C prints is exact before rounding
    assert all(sum(full.matrix[i][k] * inv[k][j] for k in range(2)) == (i == j) for i in range(2) for j in range(2))


def test_a_single_joint_spec_is_not_a_joints_document_and_a_joints_spec_is_not_single():
    single = {k: v for k, v in BASE.items() if k != "joint"} | {"plant": {"order": 2, "input_gain": 1}}
    assert not is_joints_document(single) and is_joints_document(BASE)
    with pytest.raises(SpecError) as info:
        parse_spec(copy.deepcopy(BASE))
    assert info.value.field == "plant.joints"


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"


def test_the_example_takes_m0_from_its_rig_and_the_rig_must_have_j_joints():
    spec = load_any_spec(EXAMPLE)
    assert isinstance(spec, JointsSpec) and spec.inertia.kind == "model" and spec.model == spec.rig.nominal()
    data = tomllib.loads(EXAMPLE.read_text())
    data["plant"]["joints"] = 3
    with pytest.raises(SpecError) as info:
        parse_joints_spec(data)
    assert info.value.field == "rig.joints"
