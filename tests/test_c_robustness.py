"""ASan + UBSan over long random closed loops, and the documented non-finite behaviour."""

from __future__ import annotations

import math

import pytest
from c_harness import STRICT, build_shared, run, write
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec

DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include "lname.h"

static double lcg(unsigned long *s) { *s = *s * 6364136223846793005UL + 1442695040888963407UL; return (double)(*s >> 11) / 9007199254740992.0 - 0.5; }

int main(void)
{
    lname_state st;
    lname_real r[UNAME_N + 1];
    double x[UNAME_N] = {0}, xi = 0.3;
    unsigned long seed = 12345;
    long k;
    int i;
    lname_init(&st, 0);
    for (k = 0; k < 100000; ++k) {
        double u;
        for (i = 0; i <= UNAME_N; ++i) r[i] = (lname_real)(0.05 * lcg(&seed));
        if (k % 997 == 0) r[0] = (lname_real)0;  /* exact zero errors exercise the e = 0 path */
        u = (double)lname_step(&st, (lname_real)(x[0] + 1e-6 * lcg(&seed)), r);
        for (i = 0; i + 1 < UNAME_N; ++i) x[i] += (double)UNAME_TS * x[i + 1];
        x[UNAME_N - 1] += (double)UNAME_TS * (u + xi + 0.1 * lcg(&seed));
        if (!isfinite(x[0])) { printf("diverged at %ld\n", k); return 2; }
    }
    printf("ok %g %lu\n", (double)st.u, st.faults);
    return 0;
}
"""


def _design(n, m, linear=False, scheme="euler", scalar="double"):
    doc = minimal_doc(n, m)
    doc["name"] = f"san{n}{m}{int(linear)}{scheme}{scalar}"
    doc["codegen"] = {"scheme": scheme, "scalar": scalar}
    if linear:
        doc["controller"]["rho"] = 1
        doc["observer"]["iota"] = 0
    return derive(parse_spec(doc))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("n", "m", "linear", "scheme", "scalar"),
    [
        (1, 1, False, "euler", "double"),
        (2, 3, False, "euler", "double"),
        (3, 2, False, "rk4", "double"),
        (2, 3, True, "euler", "double"),
        (2, 2, False, "euler", "float"),
        (2, 3, False, "implicit", "double"),
        (2, 3, True, "implicit", "double"),
        (1, 4, False, "implicit", "float"),
    ],
)
def test_sanitizers_report_nothing(tmp_path, n, m, linear, scheme, scalar):
    design = _design(n, m, linear, scheme, scalar)
    folder = write(design, tmp_path)
    (folder / "driver.c").write_text(DRIVER.replace("UNAME", design.name.upper()).replace("lname", design.name))
    flags = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g"]
    run(["gcc", *STRICT, *flags, "driver.c", f"{design.name}.c", "-o", "driver", "-lm"], cwd=folder)
    out = run(["./driver"], cwd=folder)
    assert out.startswith("ok ") and "runtime error" not in out and "Sanitizer" not in out, out


@pytest.mark.parametrize("scheme", ["euler", "implicit"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["y", "r0", "rn"])
def test_non_finite_sample_holds_the_estimate(tmp_path, bad, where, scheme):
    design = _design(2, 3, scheme=scheme)
    ctrl = build_shared(design, tmp_path)
    state = ctrl.new_state([0.0] * design.N)
    ctrl.init(state, 0.01)
    good_u = ctrl.step(state, 0.012, [0.0, 0.0, 0.0])
    held = list(state.xhat)
    y, r = 0.012, [0.0, 0.0, 0.0]
    if where == "y":
        y = bad
    else:
        r[0 if where == "r0" else 2] = bad
    u = ctrl.step(state, y, r)
    assert u == good_u and list(state.xhat) == held
    assert state.fault == 1 and state.faults == 1
    u2 = ctrl.step(state, 0.012, [0.0, 0.0, 0.0])
    assert math.isfinite(u2) and state.fault == 0 and state.faults == 1
    assert all(math.isfinite(v) for v in state.xhat)


def test_init_with_non_finite_measurement(tmp_path):
    design = _design(1, 1)
    ctrl = build_shared(design, tmp_path)
    state = ctrl.new_state([5.0, 5.0])
    ctrl.init(state, math.nan)
    assert list(state.xhat) == [0.0, 0.0] and state.fault == 1 and state.faults == 1 and state.u == 0.0
    ctrl.init(state, 0.25)
    assert list(state.xhat) == [0.25, 0.0] and state.fault == 0 and state.faults == 0


@pytest.mark.parametrize("scheme", ["euler", "implicit"])
def test_zero_error_gives_zero_correction(tmp_path, scheme):
    """e = 0 exactly: no inf·0 from |e|^ι (nor, implicit, from log 0); the observer moves
    by its chain terms alone, here none."""
    design = _design(2, 3, scheme=scheme)
    ctrl = build_shared(design, tmp_path)
    state = ctrl.new_state([0.5, 0.0, 0.0, 0.0, 0.0])
    ctrl.step(state, 0.5, [0.5, 0.0, 0.0])
    assert list(state.xhat) == [0.5, 0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("scheme", ["euler", "implicit"])
def test_overflowed_estimate_is_flagged_not_applied(tmp_path, scheme):
    """A diverged estimate makes the law non-finite: the step keeps the last u, fault = 2,
    and restarts the estimate from this y (DESIGN.md §3), so the next sample is good again."""
    design = _design(2, 3, scheme=scheme)
    ctrl = build_shared(design, tmp_path)
    state = ctrl.new_state([0.0] * design.N)
    ctrl.init(state, 0.0)
    good = ctrl.step(state, 0.0, [0.0, 0.0, 0.0])
    state.xhat[2] = math.inf  # ξ̂_0 has overflowed, as in a diverging loop
    assert ctrl.step(state, 0.25, [0.0, 0.0, 0.0]) == good
    assert state.fault == 2 and state.faults == 1 and list(state.xhat) == [0.25] + [0.0] * (design.N - 1)
    assert math.isfinite(ctrl.step(state, 0.25, [0.0, 0.0, 0.0])) and state.fault == 0 and state.faults == 1
