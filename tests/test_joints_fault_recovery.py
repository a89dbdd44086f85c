"""Faults the multi-joint step recovers from, as the single joint's does (issue 27, item 3;
``test_fault_recovery.py``): one huge finite y, a run of r = DBL_MAX, a NaN in x̂. Each in
a closed loop of the arm's C (M0 = model) around the true arm of ``test_joints_c``.

Before the fix the step held x̂ as it was on a non-finite torque: after one y = 1e300 the
estimate stayed infinite and fault = 2 came on every later sample, the torque held for good.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from joint_docs import design
from test_joints_c import TS, accel, library, references

from rftc.verification.harness.joints_loop import closed_loop

K, HIT = 3000, 1500  # 0.3 s, the fault at 0.15 s
DBL_MAX = sys.float_info.max


def _run(lib, hit=None, r_hit=(), corrupt=None):
    """(q − r, fault per sample): ``hit`` (k, j, y) replaces joint j's reading at k;
    ``r_hit`` the samples whose r are all DBL_MAX; ``corrupt`` k puts NaN into x̂_0 before k."""
    state = lib.init(np.zeros(2))
    faults, k = [], [0]

    def step(y, r):
        if hit is not None and k[0] == hit[0]:
            y = y.copy()
            y[hit[1]] = hit[2]
        if k[0] in r_hit:
            r = np.full_like(r, DBL_MAX)
        if corrupt is not None and k[0] == corrupt:
            state.xhat[0] = math.nan
        tau = lib.step(state, y, r)
        faults.append(state.fault)
        k[0] += 1
        return tau

    run = closed_loop(step, accel, references(K), TS, np.zeros(2), substeps=2)
    return run.error, np.array(faults), state


@pytest.fixture(scope="module")
def arm_lib(tmp_path_factory):
    """The finite-time design's C and its linear baseline's (the one a huge y overflows)."""
    d = design("model", limit=1000)
    return {
        "design": library(d, tmp_path_factory.mktemp("arm_fault")),
        "linear": library(d.baseline(), tmp_path_factory.mktemp("arm_fault_lin")),
    }


def _runs_of_fault_2(faults):
    flagged = np.flatnonzero(faults)
    assert set(faults[flagged]) <= {2}
    return flagged


@pytest.fixture(scope="module")
def clean_linear_error(arm_lib):
    """q − r of the linear baseline's C with no fault: the same run for either joint's hit."""
    return _run(arm_lib["linear"])[0]


@pytest.mark.parametrize("joint", [0, 1])
def test_one_huge_y_into_the_linear_observer_restarts_and_returns_to_fault_0(arm_lib, clean_linear_error, joint):
    lib = arm_lib["linear"]
    clean = clean_linear_error
    err, faults, state = _run(lib, hit=(HIT, joint, 1e300))
    # the observers take y = 1e300 and overflow a few samples later: flagged there, restarted
    # from y, then good for good (before the fix: fault 2 on every sample from there on)
    flagged = _runs_of_fault_2(faults)
    assert 1 <= flagged.size <= 3 and HIT <= flagged[0] and flagged[-1] <= HIT + 8, flagged
    assert np.all(np.isfinite(state.xhat[:])) and state.fault == 0
    # tracking comes back: the last 0.05 s within ten times the clean run's error there
    assert np.abs(err[-500:]).max() < 10 * np.abs(clean[-500:]).max() + 1e-4


@pytest.mark.parametrize("kind", ["design", "linear"])
@pytest.mark.parametrize("case", [{"hit": (HIT, 0, 1e300)}, {"hit": (HIT, 1, 1e300)}, {"r_hit": set(range(HIT, HIT + 6))}, {"corrupt": HIT}])
def test_a_non_finite_estimate_is_never_reported_as_fault_0(arm_lib, kind, case):
    """The flag comes on the sample that overflowed: after every step, fault = 0 only with
    every estimate finite (before the fix x^ went infinite with fault 0 on that sample)."""
    lib = arm_lib[kind]
    state = lib.init(np.zeros(2))
    r = references(HIT + 50)
    y = np.zeros(2)
    for k in range(HIT + 50):
        yy, rr = y.copy(), r[k]
        if "hit" in case and k == case["hit"][0]:
            yy[case["hit"][1]] = case["hit"][2]
        if "r_hit" in case and k in case["r_hit"]:
            rr = np.full_like(rr, DBL_MAX)
        if "corrupt" in case and k == case["corrupt"]:
            state.xhat[0] = math.nan
        lib.step(state, yy, rr)
        assert state.fault != 0 or np.all(np.isfinite(lib.xhat(state))), (k, state.fault, lib.xhat(state))
    assert state.fault == 0 and np.all(np.isfinite(lib.xhat(state)))


def test_a_nan_in_the_estimate_restarts_it_from_y(arm_lib):
    _, faults, state = _run(arm_lib["design"], corrupt=HIT)
    assert list(np.flatnonzero(faults)) == [HIT] and faults[HIT] == 2
    assert np.all(np.isfinite(state.xhat[:]))


def test_the_restart_sets_each_joint_to_its_own_y(arm_lib):
    """x̂ = (y_j, 0, …, 0) per joint block, τ the last applied, fault = 2, faults counted."""
    lib = arm_lib["design"]
    y, r = np.array([0.1, -0.2]), references(2)[1]
    s = lib.init(np.zeros(2))
    last = lib.step(s, np.zeros(2), references(1)[0])
    s.xhat[3] = math.nan
    tau = lib.step(s, y, r)
    x = lib.xhat(s)
    n0 = lib.design.joints[0].N
    assert np.array_equal(tau, last) and s.fault == 2 and s.faults == 1
    assert x[0] == 0.1 and x[n0] == -0.2 and np.count_nonzero(x) == 2
