"""``observer.innovation_limit`` for J joints (issue 22 item 3, issue 27 item 3): the
multi-joint C rejects an outlier y_j as the single joint's does (fault 3, joint j's
observer and M0 get y_j = x̂_j0), restarts after ``max_rejects`` in a row (fault 2), and
verify's outlier rows catch C that does otherwise. Before, the key was refused (exit 2)."""

from __future__ import annotations

import copy
import math
import re
import shutil

import numpy as np
import pytest
from c_harness import STRICT, run
from joint_docs import BASE, design
from test_joints_c import recorded

from rftc.designer.codegen import generate_files
from rftc.designer.errors import SpecError
from rftc.designer.joints import parse_joints_spec
from rftc.verification.checks.verify import JOINTS_REPLAY_TOL, joints_innovation_rows, joints_outlier_checks
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.joints import build_joints_library
from rftc.verification.reference.law import ChannelsReference

#: joint 1 rejects beyond 0.05 rad, three in a row at most; joint 0 takes every finite y
LIMITED = {**copy.deepcopy(BASE), "joint": {"1": {"controller": {"poles": {"bandwidth": 40}}, "observer": {"innovation_limit": "0.05", "max_rejects": 3}}}}


def _gated(kind="model", scheme="euler", scalar="double"):
    return design(kind, scheme, scalar, d=LIMITED)


def _library(d, tmp_path, mutate=None):
    files = dict(generate_files(d))
    if mutate is not None:
        before = files["arm.c"]
        files["arm.c"] = mutate(before)
        assert files["arm.c"] != before
    return build_joints_library(files, d, tmp_path)


def test_the_limit_is_per_joint_and_its_rules_name_the_joint():
    spec = parse_joints_spec(copy.deepcopy(LIMITED))
    assert [j.observer.innovation_limit for j in spec.joints] == [None, pytest.approx(0.05)]
    bad = copy.deepcopy(LIMITED)
    bad["joint"]["1"]["observer"]["innovation_limit"] = 0
    with pytest.raises(SpecError, match=r"joint\[1\]\.observer\.innovation_limit"):
        parse_joints_spec(bad)


def test_a_plain_design_keeps_its_state_and_step():
    # no limit anywhere: no rejects member, no gate (the interface of generated/two-link-arm)
    files = dict(generate_files(design("model")))
    assert "rejects" not in files["arm.h"] and "rejects" not in files["arm.c"]
    gated = dict(generate_files(_gated()))
    assert "int rejects[ARM_J];" in gated["arm.h"] and "ARM_J1_INNOVATION_LIMIT_" in gated["arm.c"]
    assert "ARM_J0_INNOVATION_LIMIT_" not in gated["arm.c"]


@pytest.mark.parametrize(("kind", "scheme"), [("model", "euler"), ("matrix", "rk4"), ("model", "implicit")])
def test_an_outlier_is_rejected_as_the_reference_predicts(tmp_path, kind, scheme):
    d = _gated(kind, scheme)
    lib = _library(d, tmp_path)
    y, r = recorded()
    rows = joints_outlier_checks(d, lib, ChannelsReference(d), y, r, 200, JOINTS_REPLAY_TOL)
    assert len(rows) == 2 and all(c.passed for c in rows), rows
    # by hand: the outlier's sample is the reference's step with y_1 = x^_1,0 (checked
    # above); the state it leaves: fault 3, one fault counted, joint 1's rejection counted
    s = lib.init(y[0])
    for k in range(200):
        lib.step(s, y[k], r[k])
    bad = np.array(y[200])
    bad[1] += 1.0
    lib.step(s, bad, r[200])
    assert (s.fault, s.faults, s.rejects[0], s.rejects[1]) == (3, 1, 0, 1)
    # an outlier on joint 0 (no limit) is taken: no fault 3
    bad = np.array(y[201])
    bad[0] += 1e-3
    lib.step(s, bad, r[201])
    assert (s.fault, s.rejects[1]) == (0, 0)


def test_the_float_build_rejects_too(tmp_path):
    d = _gated("model", "euler", "float")
    y, r = recorded()
    rows = joints_outlier_checks(d, _library(d, tmp_path), ChannelsReference(d), y, r, 200, 1e-5)
    assert all(c.passed for c in rows), rows


#: C that gets the outlier path wrong, each caught by a row of joints_outlier_checks
MUTANTS = {
    "gate ignored": lambda t: t.replace("seen[1] = s->xhat[5];", "seen[1] = y[1];"),
    "no fault 3": lambda t: t.replace("fault = 3;", "fault = 0;"),
    "rejects not counted": lambda t: t.replace("s->rejects[1] += 1;", "s->rejects[1] = 0;"),
    "M0 from the outlier": lambda t: t.replace("arm_inertia_(seen, m);", "arm_inertia_(y, m);"),
    "no restart after max_rejects": lambda t: t.replace("if (s->rejects[1] >= 3) {", "if (s->rejects[1] >= 3000) {"),
}


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_a_planted_fault_in_the_outlier_path_fails_a_row(tmp_path, mutant):
    d = _gated()
    y, r = recorded()
    rows = joints_outlier_checks(d, _library(d, tmp_path, MUTANTS[mutant]), ChannelsReference(d), y, r, 200, JOINTS_REPLAY_TOL)
    assert not all(c.passed for c in rows), mutant


def test_the_innovation_row_compares_the_clean_run_with_each_limit():
    d = _gated()
    # joint 1's estimate lags y by 0.01, then 0.07 (beyond 0.05), from x^ = y0 at init
    y = np.array([[0.0, 0.0], [0.0, 0.01], [0.0, 0.08]])
    x = np.zeros((3, sum(j.N for j in d.joints)))
    x[:, 5] = [0.0, 0.01, 0.01]
    (row,) = joints_innovation_rows(d, y, x, y[0])
    assert row.value == pytest.approx(0.07) and not row.passed
    (row,) = joints_innovation_rows(d, y[:2], x[:2], y[0])
    assert row.value == pytest.approx(0.01) and row.passed
    assert math.isclose(row.tolerance, 0.05)


@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize(("kind", "scheme"), [("model", "euler"), ("diagonal", "implicit"), ("model", "implicit")])
def test_strict_gcc_and_clang_with_the_limit(tmp_path, kind, scheme, scalar):
    write_tree(tmp_path, generate_files(_gated(kind, scheme, scalar)))
    for cc in ["gcc"] + (["clang"] if shutil.which("clang") else []):
        run([cc, *STRICT, "example_main.c", "arm.c", "-o", f"example-{cc}", "-lm"], cwd=tmp_path)
    text = (tmp_path / "arm.c").read_text()
    assert "malloc" not in text and re.findall(r"#include <(\w+\.h)>", text) == ["math.h"]
    out = run([f"./example-{'gcc'}"], cwd=tmp_path)
    errors = [float(line.rsplit("=", 1)[1]) for line in out.splitlines() if "max |q - r|" in line]
    assert len(errors) == 2 and max(errors) < 1e-3 and "faults 0" in out, out
