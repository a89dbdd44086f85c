"""Float builds at large angles (issue 14, item 7): multi-turn joints and wheels.

The loop of tests/test_fault_recovery.py (the bundled design around its nominal plant,
r = q0 + 5° sin 2πt) at offsets q0. Before, x̂_0 was one float, whose ulp at 1000 rad is
6.1e-5 rad: each update's increment Ts·dx_0 lost its low bits and the peak error grew with
|q0| (7.4e-5 rad at 0, 4.2e-3 at 1000, 0.1 at 10000). Now x̂_0 = xhat[0] + xhat0_lo,
two floats, and the observer runs relative to xhat[0] (c99_print.C99Printer._offset).
What is left is the float interface itself: y and r are rounded to float before the step
sees them, and a double controller fed the same rounded y and r does as well (or badly).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from c_harness import build_shared
from spec_docs import example_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec

A, W, TS, K = math.radians(5), 2 * math.pi, 1e-4, 20000


def _controller(tmp_path_factory, scalar):
    doc = example_doc()
    doc["name"] = f"big_{scalar}"
    doc["codegen"] = {"scalar": scalar}
    doc.pop("rig")
    design = derive(parse_spec(doc))
    return build_shared(design, tmp_path_factory.mktemp(design.name)), float(design.spec.psi0)


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    return {s: _controller(tmp_path_factory, s) for s in ("float", "double")}


def _peak(ctrl, psi0, q0, round_inputs=False):
    """max |q − r| over t in [0.5, 2] s, and x̂_0 per sample (as hi + lo where there is a lo)."""
    cast = (lambda v: float(np.float32(v))) if round_inputs else (lambda v: v)
    x, state = [q0, 0.0], ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(state, cast(q0))
    err, x0 = np.empty(K), []
    for k in range(K):
        t = k * TS
        r = [q0 + A * math.sin(W * t), A * W * math.cos(W * t), -A * W * W * math.sin(W * t)]
        u = ctrl.step(state, cast(x[0]), [cast(v) for v in r])
        x0.append(Fraction(state.xhat[0]) + Fraction(state.xhat0_lo))
        for _ in range(10):
            x = [x[0] + TS / 10 * x[1], x[1] + TS / 10 * (0.8 * psi0 * u + 5 * math.sin(W * 0.5 * t) + 2)]
        err[k] = x[0] - r[0]
    return float(np.abs(err[5000:]).max()), x0


def test_float_error_does_not_grow_at_1000_rad(controllers):
    ctrl, psi0 = controllers["float"]
    at_zero, _ = _peak(ctrl, psi0, 0.0)
    at_1000, _ = _peak(ctrl, psi0, 1000.0)
    # measured 7.42e-5 and 9.17e-5 rad (before: 4.2e-3 at 1000 rad, 56 times the 0-rad value)
    assert at_1000 < 1.5 * at_zero


def test_what_is_left_is_the_rounding_of_y_and_r(controllers):
    ctrl, psi0 = controllers["float"]
    wide, psi0 = controllers["double"]
    for q0 in (100.0, 1000.0):
        mine, _ = _peak(ctrl, psi0, q0)
        floor, _ = _peak(wide, psi0, q0, round_inputs=True)
        # a double controller given the same float-rounded y and r: measured 1.56e-4 and
        # 8.71e-5 rad against the float build's 1.57e-4 and 9.17e-5
        assert mine < 1.25 * floor, (q0, mine, floor)


def test_double_builds_keep_one_word_for_x0(controllers):
    ctrl, _ = controllers["double"]
    state = ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(state, 1000.0)
    ctrl.step(state, 1000.0 + 1e-3, [1000.0, 0.0, 0.0])
    assert state.xhat0_lo == 0.0 and state.xhat[0] != 1000.0
