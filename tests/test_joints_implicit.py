"""The implicit scheme (backward Euler, current order) for J joints (issue 22 item 3).
Before, a multi-joint spec with ``codegen.scheme = "implicit"`` was exit 2.

The multi-joint C solves each joint's backward-Euler stage with the single joint's Newton
(``C99Printer.solve_functions``); the reference (``ChannelsReference``) solves it by
bisection (``reference.innovation_powers``), a second method. Current order: x̂_k from
y_k and a_{k−1} = M0(y_k)⁻¹·τ_{k−1}, then τ_k = law(x̂_k)."""

from __future__ import annotations

import dataclasses
import math
import re
import sys

import numpy as np
import pytest
from joint_docs import design
from joint_mutants import FAULTS
from test_joints_c import REPLAY_TOL, library, recorded

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec
from rftc.verification.harness.build import build_library
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.joints_loop import replay
from rftc.verification.reference.law import ChannelsReference, ReferenceController, controller_functions

KINDS = ("diagonal", "matrix", "model")


@pytest.mark.parametrize("kind", KINDS)
def test_the_implicit_c_replays_the_reference(tmp_path, kind):
    d = design(kind, "implicit")
    result = replay(library(d, tmp_path, kind=kind), ChannelsReference(d), *recorded())
    assert result.passes(REPLAY_TOL), result


def test_the_float_build_replays_to_float_precision(tmp_path):
    d = design("model", "implicit", "float")
    result = replay(library(d, tmp_path, kind="model"), ChannelsReference(d), *recorded())
    assert result.passes(1e-4), result


def test_the_reference_takes_the_current_order():
    # by hand, from init at y0 = 0 with no torque applied yet: the first sample advances the
    # observers with a = 0 before the law, so x^_1 is the single joint's backward Euler step
    # from x^ = 0 with u = 0, and tau_1 = M0 * v(x^_1)
    d = design("matrix", "implicit")
    ref = ChannelsReference(d)
    assert ref.law_after_observe and not ChannelsReference(design("matrix", "euler")).law_after_observe
    s = ref.initial(np.zeros(2))
    y, r = np.array([1e-3, -2e-3]), np.zeros((2, 3))
    tau = ref.step(s, y, r)
    for j, jd in enumerate(d.joints):
        c = ReferenceController.from_design(jd)
        fns = controller_functions(c.structure)
        p = list(c.params)
        x1 = np.array(fns["observe"](np.zeros(jd.N), y[j], 0.0, p)).ravel()
        assert np.allclose(s.xhat[j], x1, rtol=1e-15, atol=0)
    # the law at x^_1 (psi0 = 1: v itself), then M0
    v = []
    for j, jd in enumerate(d.joints):
        c = ReferenceController.from_design(jd)
        p = list(c.params)
        p[2 * c.structure.n + 2 * c.structure.N] = 1.0
        unsaturated = dataclasses.replace(c.structure, has_u_min=False, has_u_max=False)  # tau is saturated, not v
        v.append(float(controller_functions(unsaturated)["law"](s.xhat[j], r[j], p)))
    m0 = np.array([[float(x) for x in row] for row in d.spec.inertia.matrix])
    assert np.allclose(tau, np.clip(m0 @ np.array(v), -50, 50), rtol=1e-14, atol=0)


@pytest.mark.slow
def test_a_diagonal_m0_is_j_single_joint_implicit_controllers(tmp_path):
    """Decentralised: joint j is the single-joint implicit controller with ψ0 = 1/M0_jj, the
    one verified on its own; equal to round-off (h·ψ0 is one constant there, h and 1/M0 here)."""
    d = design("diagonal", "implicit")
    joints = library(d, tmp_path / "joints", kind="diagonal")
    singles = []
    for j, jd in enumerate(d.joints):
        m0 = d.spec.inertia.matrix[j][j]
        doc = {
            "name": f"single{j + 1}",
            "plant": {"order": 2, "input_gain": str(1 / m0)},
            "disturbance": {"order": jd.m},
            "controller": {"rho": "7/10", "gains": [str(v) for v in jd.c], "u_min": -50, "u_max": 50},
            "observer": {"iota": "-2/15", "gains": [str(v) for v in jd.ell]},
            "sampling": {"period": "1e-4"},
            "codegen": {"scheme": "implicit"},
        }
        sd = derive(parse_spec(doc))
        folder = tmp_path / sd.name
        write_tree(folder, generate_files(sd))
        singles.append(build_library(folder, sd.name))
    y, r = recorded()
    s_joint = joints.init(y[0])
    s_single = [c.init(float(y[0][j])) for j, c in enumerate(singles)]
    taus, worst = [], 0.0
    for k in range(len(y)):
        tau = joints.step(s_joint, y[k], r[k])
        single = [c.step(s_single[j], float(y[k][j]), list(r[k][j])) for j, c in enumerate(singles)]
        taus.append(single)
        worst = max(worst, float(np.abs(tau - np.array(single)).max()))
    assert worst <= 1e-9 * float(np.abs(np.array(taus)).max()), worst


def _newton_short(text: str, kind: str) -> str:
    return re.sub(r"for \(i = 0; i < (\d+); \+\+i\) \{", "for (i = 0; i < 1; ++i) {", text, count=1)


def _predictor_order(text: str, kind: str) -> str:
    # the observers fed the torques of this sample (predictor order) instead of the last ones
    law = "arm_law_(s->xhat, m, r, t);" if kind == "model" else "arm_law_(s->xhat, r, t);"
    observe = "arm_observe_(s, m, y, s->u);" if kind == "model" else "arm_observe_(s, y, s->u);"
    assert observe in text and law in text
    text = text.replace(f"    {observe}\n", "", 1)
    return text.replace(f"    {law}\n", f"    {law}\n    {observe.replace('s->u', 't')}\n", 1)


def _stage_constant_off(text: str, kind: str) -> str:
    return re.sub(r"(#define ARM_J1_TS_A2_ \(\(arm_real\))([0-9.e+-]+)\)", lambda m: f"{m.group(1)}{float(m.group(2)) * (1 + 1e-6)!r})", text, count=1)


IMPLICIT_FAULTS = {"newton_one_iteration": _newton_short, "predictor_order": _predictor_order, "stage_a2_1e-6": _stage_constant_off}


@pytest.mark.parametrize("fault", sorted(FAULTS | IMPLICIT_FAULTS))
def test_a_planted_fault_fails_the_replay(tmp_path, fault):
    kind = "model"
    d = design(kind, "implicit")
    mutate = (FAULTS | IMPLICIT_FAULTS)[fault]

    def changed(text: str, k: str) -> str:
        out = mutate(text, k)
        assert out != text
        return out

    result = replay(library(d, tmp_path, changed, kind), ChannelsReference(d), *recorded())
    assert not result.passes(REPLAY_TOL), result


@pytest.fixture(scope="module")
def implicit_libs(tmp_path_factory):
    d = design("model", "implicit", limit=1000)
    return {
        "design": library(d, tmp_path_factory.mktemp("impl"), kind="model"),
        "linear": library(d.baseline(), tmp_path_factory.mktemp("impl_lin"), kind="model"),
    }


@pytest.mark.parametrize("kind", ["design", "linear"])
@pytest.mark.parametrize("case", [{"hit": (300, 0, 1e300)}, {"hit": (300, 1, 1e300)}, {"r_hit": set(range(300, 306))}, {"corrupt": 300}])
def test_the_implicit_step_flags_the_sample_that_overflowed_and_recovers(implicit_libs, kind, case):
    """Issue 27 item 3 for the current order: fault = 0 only with every estimate finite (the
    flag on the sample that overflowed), and fault 0 again once the inputs are clean."""
    lib = implicit_libs[kind]
    y, r = recorded()
    state = lib.init(y[0])
    flagged = []
    for k in range(350):
        yy, rr = y[k].copy(), r[k]
        if "hit" in case and k == case["hit"][0]:
            yy[case["hit"][1]] = case["hit"][2]
        if "r_hit" in case and k in case["r_hit"]:
            rr = np.full_like(rr, sys.float_info.max)
        if "corrupt" in case and k == case["corrupt"]:
            state.xhat[0] = math.nan
        lib.step(state, yy, rr)
        assert state.fault != 0 or np.all(np.isfinite(lib.xhat(state))), (k, state.fault)
        if state.fault:
            flagged.append(k)
    # backward Euler may take a 1e300 without overflowing (then nothing is flagged); what is
    # flagged comes from the fault on, and ends
    assert not flagged or (300 <= flagged[0] and flagged[-1] <= 320), flagged
    if "corrupt" in case:
        assert flagged == [300]
    assert state.fault == 0 and np.all(np.isfinite(lib.xhat(state)))
