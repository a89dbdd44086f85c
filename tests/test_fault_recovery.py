"""Faults the step recovers from (issue 14, item 6): a NaN in the estimate, one huge finite
sample, one finite outlier, and a real jump of y, each in a closed loop around the nominal
plant q'' = 0.8·ψ0·u + ξ(t) of the bundled example (Euler, 10 substeps per sample).

Before the restart (fault = 2 held the estimate as it was) each of the first two opened
the loop for good: fault = 2 on every later sample. Without ``observer.innovation_limit``
a single 1e6 rad sample drives the finite-time design thousands of radians off.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from c_harness import build_shared
from spec_docs import example_doc

from rftc.designer.design import derive
from rftc.designer.errors import SpecError
from rftc.designer.joints import parse_any
from rftc.designer.spec.model import parse_spec

A, W, TS = math.radians(5), 2 * math.pi, 1e-4
K, HIT = 20000, 10000  # 2 s, the fault at 1 s
#: Samples after the fault by which |q − r| is back within twice the clean run's peak for
#: good, and the worst |q − r| on the way. Measured when written: a NaN in x̂ 1334
#: samples (133 ms; implicit 1015), 1.9e-3 rad; one huge sample into the linear design
#: 1810, 6.6e-3 rad; a 0.5 rad jump of y followed after 5 rejects 1494, 7.5e-3 rad
#: (double and float alike). The restart drops ξ̂, which the observer then re-learns.
RECOVERED_WITHIN, WORST = 2500, 1e-2


def _design(scalar="double", linear=False, scheme="euler", rig=False, **observer):
    doc = example_doc()
    tag = hashlib.sha256(repr(sorted(observer.items())).encode()).hexdigest()[:8] if observer else ""
    doc["name"] = f"fr_{scalar}_{scheme}{'_lin' if linear else ''}{'_rig' if rig else ''}{'_g' + tag if tag else ''}"
    doc["codegen"] = {"scalar": scalar, "scheme": scheme}
    if not rig:
        doc.pop("rig")
    doc["observer"].update(observer)
    spec = parse_spec(doc)
    return derive(spec.linear_baseline() if linear else spec)


def _loop(ctrl, psi0, hit=None, corrupt=None, shift=0.0):
    """(q − r per sample, the fault flag per sample); ``hit`` {k: y} replaces readings,
    ``corrupt`` (k, j) puts NaN into x̂_j before sample k, ``shift`` offsets y from HIT on."""
    x, state = [0.0, 0.0], ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(state, 0.0)
    err, faults = np.empty(K), np.empty(K, dtype=int)
    for k in range(K):
        t = k * TS
        r = [A * math.sin(W * t), A * W * math.cos(W * t), -A * W * W * math.sin(W * t)]
        y = x[0] + (shift if k >= HIT else 0.0)
        y = hit.get(k, y) if hit else y
        if corrupt and k == corrupt[0]:
            state.xhat[corrupt[1]] = math.nan
        u = ctrl.step(state, y, [v + (shift if k >= HIT and i == 0 else 0.0) for i, v in enumerate(r)])
        faults[k] = state.fault
        for _ in range(10):
            x = [x[0] + TS / 10 * x[1], x[1] + TS / 10 * (0.8 * psi0 * u + 5 * math.sin(W * 0.5 * t) + 2)]
        err[k] = x[0] - r[0]
    return err, faults


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    cache = {}

    def get(**kw):
        key = tuple(sorted(kw.items()))
        if key not in cache:
            design = _design(**kw)
            cache[key] = (build_shared(design, tmp_path_factory.mktemp(design.name)), float(design.spec.psi0))
        return cache[key]

    return get


def _recovery(err, clean):
    """Samples after HIT until |q − r| stays within twice the clean run's peak (t > 0.5 s)."""
    band = 2 * np.abs(clean[5000:]).max()
    outside = np.flatnonzero(np.abs(err[HIT:]) > band)
    return 0 if outside.size == 0 else int(outside[-1]) + 1


@pytest.mark.parametrize(("scalar", "scheme", "j"), [("double", "euler", 0), ("double", "euler", 4), ("float", "euler", 0), ("double", "implicit", 3)])
def test_a_nan_in_the_estimate_restarts_it_from_y(built, scalar, scheme, j):
    ctrl, psi0 = built(scalar=scalar, scheme=scheme)
    clean, _ = _loop(ctrl, psi0)
    err, faults = _loop(ctrl, psi0, corrupt=(HIT, j))
    # flagged on the sample itself (u and the estimates u does not read are tested before
    # the predictor order's update), then good
    assert list(np.flatnonzero(faults)) == [HIT]
    assert faults[HIT] == 2
    assert _recovery(err, clean) < RECOVERED_WITHIN and np.abs(err).max() < WORST


@pytest.mark.parametrize(("scalar", "huge"), [("double", 1e300), ("float", 1e30)])
def test_one_huge_finite_sample_opens_the_loop_for_one_sample(built, scalar, huge):
    # without the innovation limit (on by default since issue 27), which would reject it
    ctrl, psi0 = built(scalar=scalar, linear=True, innovation_limit=False)
    clean, _ = _loop(ctrl, psi0)
    err, faults = _loop(ctrl, psi0, hit={HIT: huge})
    # the linear observer takes it and overflows: flagged and restarted from y on that very
    # sample (issue 27: the flag came one call late, from the next sample's law); the next
    # sample's update, from x̂_0 = huge back to the plant's y, overflows too and restarts
    # from that good y
    assert list(np.flatnonzero(faults)) == [HIT, HIT + 1]
    assert faults[HIT] == faults[HIT + 1] == 2
    assert _recovery(err, clean) < RECOVERED_WITHIN and np.abs(err).max() < WORST


def test_the_innovation_limit_rejects_a_1e6_outlier(built):
    bare, psi0 = built(innovation_limit=False)
    clean, _ = _loop(bare, psi0)
    off, faults = _loop(bare, psi0, hit={HIT: 1e6})
    # without a limit (innovation_limit = false) the outlier is a finite sample like any
    # other: never flagged, and the finite-time loop is driven far off
    assert not faults.any() and np.abs(off).max() > 1.0
    gated, _ = built(innovation_limit="0.01")
    assert np.array_equal(_loop(gated, psi0)[0], clean)  # a limit that never fires changes no bit
    err, faults = _loop(gated, psi0, hit={HIT: 1e6})
    assert list(np.flatnonzero(faults)) == [HIT] and faults[HIT] == 3
    # the observer predicted over that one sample: 1.3e-5 rad from the clean run when written
    assert np.abs(err - clean).max() < 1e-4


def test_a_jump_of_y_beyond_the_limit_is_followed_after_max_rejects(built):
    ctrl, psi0 = built(innovation_limit="0.01", max_rejects=5)
    clean, _ = _loop(ctrl, psi0)
    # the sensor is re-homed by 0.5 rad at HIT (and the reference with it): 5 samples are
    # rejected as outliers, the sixth restarts the observer from y, then all is good
    err, faults = _loop(ctrl, psi0, shift=0.5)
    assert list(faults[HIT : HIT + 7]) == [3, 3, 3, 3, 3, 2, 0] and not faults[HIT + 7 :].any()
    # y and r moved together, so the plant itself should stay on r once the observer restarted
    assert _recovery(err, clean) < RECOVERED_WITHIN and np.abs(err).max() < WORST


@pytest.mark.parametrize(
    ("observer", "field", "rule"),
    [
        ({"innovation_limit": 0}, "observer.innovation_limit", "must be > 0"),
        ({"innovation_limit": "-1e-3"}, "observer.innovation_limit", "must be > 0"),
        ({"innovation_limit": "abc"}, "observer.innovation_limit", ""),
        ({"innovation_limit": False, "max_rejects": 3}, "observer.max_rejects", "needs an observer.innovation_limit"),
        ({"innovation_limit": True}, "observer.innovation_limit", "or false (no limit)"),
        ({"innovation_limit": 1, "max_rejects": 0}, "observer.max_rejects", "must be an integer"),
        ({"innovation_limit": 1, "max_rejects": 2.5}, "observer.max_rejects", "must be an integer"),
        ({"innovation_limit": 1, "max_rejects": True}, "observer.max_rejects", "must be an integer"),
    ],
)
def test_bad_innovation_keys_name_the_field_and_rule(observer, field, rule):
    doc = example_doc()
    doc["observer"].update(observer)
    with pytest.raises(SpecError) as info:
        parse_spec(doc)
    assert str(info.value).startswith(f"{field}:") and rule in str(info.value)


@pytest.mark.parametrize("outlier", [1e15, 1e220, 7.0, -1e300])
def test_the_default_limit_rejects_one_finite_outlier(built, outlier):
    """Issue 27: the paper's design as bundled (no innovation_limit key) took one finite
    y = 1e15 and ran the loop off (|q| 1e12 rad here, x̂ to 1e188 for y = 1e220) with
    fault 0 on every sample. The default limit, one revolution of the manipulator's sensor
    (6.283 rad), rejects it: fault 3 on that sample only, the loop as without the outlier."""
    ctrl, psi0 = built(rig=True)
    clean, clean_faults = _loop(ctrl, psi0)
    err, faults = _loop(ctrl, psi0, hit={HIT: outlier})
    assert not clean_faults.any()  # the clean run never reaches the limit
    assert list(np.flatnonzero(faults)) == [HIT] and faults[HIT] == 3
    assert np.abs(err - clean).max() < 1e-4


def test_the_default_limit_is_the_rig_sensor_span():
    """One span of what the rig's encoder counts cover, in the output's unit (2π rad for
    the manipulator, 1 for the chain a spec without [rig] runs on), to 4 digits; ``false``
    turns it off; every joint of a multi-joint spec gets its rig's."""
    doc = example_doc()
    assert parse_spec(doc).observer.innovation_limit == Fraction("6.283")
    assert parse_spec(doc).linear_baseline().observer.innovation_limit == Fraction("6.283")
    doc["observer"]["max_rejects"] = 4  # applies to the default limit
    assert parse_spec(doc).observer.max_rejects == 4
    doc.pop("rig")
    assert parse_spec(doc).observer.innovation_limit == 1
    doc["observer"].pop("max_rejects")
    doc["observer"]["innovation_limit"] = False
    assert parse_spec(doc).observer.innovation_limit is None
    arm = tomllib.loads((Path(__file__).parents[1] / "examples" / "two-link-arm.toml").read_text())
    # every joint of the arm gets its rig's span too (issue 27 item 3: the same for every J)
    assert [joint.observer.innovation_limit for joint in parse_any(arm).joints] == [Fraction("6.283")] * 2
    arm["observer"]["innovation_limit"] = False
    assert all(joint.observer.innovation_limit is None for joint in parse_any(arm).joints)
