"""``codegen.tunable`` for J joints (issue 22 item 3): per-joint setters in the multi-joint
C, ``NAME_set_j<j>_<section>_<parameter>``. Before, the key was refused (exit 2).

The second method is the design regenerated at the new value (``joints_at_values``),
checked through its independent CasADi reference (``ChannelsReference``)."""

from __future__ import annotations

import copy
import ctypes
import dataclasses
import math
import shutil
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
from c_harness import STRICT, run
from joint_docs import BASE, design
from test_joints_c import REPLAY_TOL, recorded

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.errors import SpecError
from rftc.designer.joints import derive_joints, parse_joints_spec
from rftc.designer.joints_at import joints_at_values, per_joint_settings
from rftc.pipeline import certified_any, verify
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.joints import build_joints_library
from rftc.verification.harness.joints_loop import replay
from rftc.verification.reference.law import ChannelsReference

TUNABLE = ["observer.bandwidth", "controller.bandwidth"]


def _doc(tunable=TUNABLE):
    d = copy.deepcopy(BASE)
    d["codegen"] = {"tunable": tunable}
    return d


def _design(kind="model", tunable=TUNABLE):
    plain = design(kind)
    if not tunable:
        return plain
    # joint_docs.design states its own [codegen]: the same spec with codegen.tunable
    spec = parse_joints_spec(_doc(tunable))
    return derive_joints(dataclasses.replace(plain.spec, joints=spec.joints))


def _lib(d, tmp_path, setup=(), mutate=None):
    files = dict(generate_files(d))
    if mutate is not None:
        before = files["arm.c"]
        files["arm.c"] = mutate(before)
        assert files["arm.c"] != before
    return build_joints_library(files, d, tmp_path, setup=setup)


def _design_with(d, settings):
    spec, calls = joints_at_values(d.spec, settings)
    return derive_joints(spec), calls


def test_the_tunable_c_at_the_spec_values_is_the_compiled_in_c_bit_for_bit(tmp_path):
    y, r = recorded()
    plain, tuned = _lib(_design(tunable=()), tmp_path / "plain"), _lib(_design(), tmp_path / "tuned")
    a, b = plain.init(y[0]), tuned.init(y[0])
    for k in range(len(y)):
        assert np.array_equal(plain.step(a, y[k], r[k]), tuned.step(b, y[k], r[k])), k
    assert np.array_equal(plain.xhat(a), tuned.xhat(b))


@pytest.mark.parametrize(
    ("settings", "changed"),
    [
        ({"joint.1.observer.bandwidth": F(150)}, {1}),
        ({"joint.0.controller.bandwidth": F(45)}, {0}),
        ({"observer.bandwidth": F(100)}, {0, 1}),
    ],
)
def test_a_setter_gives_the_regenerated_design(tmp_path, settings, changed):
    d = _design()
    at, calls = _design_with(d, settings)
    # by hand: only the joints named change their gains (l_1 = 5 omega for order 5, kappa = omega)
    for j in range(2):
        assert (at.joints[j].ell != d.joints[j].ell or at.joints[j].c != d.joints[j].c) == (j in changed)
    if "joint.1.observer.bandwidth" in settings:
        assert at.joints[1].ell[0] == 5 * 150
    lib = _lib(d, tmp_path, setup=calls)
    result = replay(lib, ChannelsReference(at), *recorded())
    assert result.passes(REPLAY_TOL), result
    # and not the spec's design: the setting did reach the C
    assert not replay(lib, ChannelsReference(d), *recorded()).passes(REPLAY_TOL)


#: a setter that writes another joint's block, or keeps the old parameter value
MUTANTS = {
    "wrong block": lambda t: t.replace("s->ell[5 + j] = g[j];", "s->ell[0 + j] = g[j];"),
    "law ignores tuned c": lambda t: t.replace("c + 2);", "c + 0);"),
}


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_a_planted_fault_in_the_setters_fails_the_replay(tmp_path, mutant):
    d = _design()
    at, calls = _design_with(d, {"joint.1.observer.bandwidth": F(150), "joint.1.controller.bandwidth": F(30)})
    result = replay(_lib(d, tmp_path, calls, MUTANTS[mutant]), ChannelsReference(at), *recorded())
    assert not result.passes(REPLAY_TOL), mutant


def test_setters_refuse_values_outside_the_certified_set_and_keep_the_gains(tmp_path):
    d = _design()
    lib = _lib(d, tmp_path)
    s = lib.init(np.zeros(2))
    before = bytes(s)
    fn = lib.lib["arm_set_j1_observer_bandwidth"]
    fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p, ctypes.c_double]
    assert [fn(ctypes.byref(s), v) for v in (-1.0, 0.0, math.nan, math.inf)] == [1, 1, 1, 1]
    assert fn(ctypes.byref(s), 1e300) == 2  # l_5 = omega^5 overflows
    assert bytes(s) == before
    assert fn(ctypes.byref(s), 150.0) == 0 and s.ell[5] == 750.0 and s.ell[0] == d.joints[0].ell[0]
    assert s.param[2] == 150.0 and s.param[0] == 120.0


def test_settings_name_the_joint():
    spec = parse_joints_spec(_doc())
    assert per_joint_settings(spec, {"joint.1.observer.bandwidth": F(1), "controller.bandwidth": F(2)}) == [
        {"controller.bandwidth": F(2)},
        {"observer.bandwidth": F(1), "controller.bandwidth": F(2)},
    ]
    for bad, rule in [
        ({"joint.2.observer.bandwidth": F(1)}, "must name a joint 0..1"),
        ({"joint.1.observer.bandwidth": F(1), "observer.bandwidth": F(2)}, "once"),
        ({"joint.0.observer.damping": F(1)}, "codegen.tunable"),
        ({"joint.0.observer.bandwidth": F(-1)}, "> 0"),
    ]:
        with pytest.raises(SpecError, match=rule) as info:
            joints_at_values(spec, bad)
        assert info.value.field == "--set"


def test_tunable_rules_hold_per_joint():
    d = _doc()
    d["joint"]["1"]["observer"] = {"gains": [1, 2, 3, 4, 5]}
    with pytest.raises(SpecError, match=r"joint\[1\]\.codegen\.tunable"):
        parse_joints_spec(d)


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_strict_gcc_and_clang_with_setters(tmp_path, scalar):
    d = _design()
    d = derive_joints(
        dataclasses.replace(d.spec, joints=tuple(dataclasses.replace(j, codegen=dataclasses.replace(j.codegen, scalar=scalar)) for j in d.spec.joints))
    )
    write_tree(tmp_path, generate_files(d))
    (tmp_path / "probe.c").write_text(
        '#include "arm.h"\nint main(void) { arm_state s; arm_real y[ARM_J] = {0, 0};\n'
        "    arm_init(&s, y);\n    return arm_set_j1_observer_bandwidth(&s, (arm_real)150) == ARM_SET_OK && s.ell[5] == (arm_real)750 ? 0 : 1; }\n"
    )
    for cc in ["gcc"] + (["clang"] if shutil.which("clang") else []):
        run([cc, *STRICT, "example_main.c", "arm.c", "-o", f"example-{cc}", "-lm"], cwd=tmp_path)
        run([cc, *STRICT, "probe.c", "arm.c", "-o", f"probe-{cc}", "-lm"], cwd=tmp_path)
        run([f"./probe-{cc}"], cwd=tmp_path)


ARM_SPEC = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"


def _arm_tunable(tmp_path) -> Path:
    text = ARM_SPEC.read_text().replace('scheme = "euler"', 'scheme = "euler"\ntunable = ["observer.bandwidth", "controller.bandwidth"]')
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_verify_set_checks_the_setters_against_the_regenerated_design(tmp_path):
    spec = _arm_tunable(tmp_path)
    design_ = certified_any(str(spec))
    settings = {"joint.0.controller.bandwidth": F(50)}
    reports = verify(design_, settings=settings, time_limit=120)
    assert all(r.passed for r in reports), [c for r in reports for c in r.checks if not c.passed]
    # planted: joint 0's controller setter stores nothing, so the C keeps omega_c = 60
    files = {d.name: {k: v for k, v in generate_files(d).items() if isinstance(v, str)} for d in (design_, design_.baseline())}
    for d in files:
        before = files[d][f"{d}.c"]
        files[d][f"{d}.c"] = before.replace("s->c[0 + j] = g[j];", "(void)g;")
        assert files[d][f"{d}.c"] != before
    reports = verify(design_, c_files=files, settings=settings, time_limit=120)
    assert not any(r.passed for r in reports)


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("joint.2.observer.bandwidth=1", "--set: must name a joint 0..1"),
        ("joint.1.observer.damping=1", "--set: joint 1: must name a parameter of codegen.tunable"),
        ("joint.1.observer.bandwidth=0", "--set: joint 1: observer.bandwidth must be > 0"),
    ],
)
def test_verify_set_of_a_bad_key_is_exit_2_naming_the_rule(tmp_path, capsys, key, message):
    assert main(["verify", str(_arm_tunable(tmp_path)), "--set", key]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
