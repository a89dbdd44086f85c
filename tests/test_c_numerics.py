"""The compiled step against eqs. (11)/(12) evaluated in Python (paper_equations.py).

Random estimates, measurements and references, including errors of every sign and of
magnitudes from 1e-9 to 1e2, so the power terms are exercised far from and near zero.
Double: |C − Python| ≤ 1e-12 × the sum of |terms| of the component (its round-off scale).
Float: the C runs in float, the Python in double; ≤ 2e-5 × the same scale. Float's unit
round-off is 6e-8; the t^k products, the pow and the storage of inputs in float each add
a few of those per term, and 2e-5 leaves room for N ≤ 8 such terms and cancellation.
"""

from __future__ import annotations

import random

import paper_equations as pe
import pytest
from c_harness import build_shared, run
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec

CASES = [
    (1, 1, "euler"),
    (2, 3, "euler"),
    (3, 2, "rk4"),
    (2, 3, "rk4"),
    (4, 4, "euler"),
    (1, 4, "rk4"),
    (1, 1, "implicit"),
    (2, 3, "implicit"),
    (3, 2, "implicit"),
    (4, 4, "implicit"),
]


def _design(n, m, scheme, scalar, linear=False, saturation=False):
    doc = minimal_doc(n, m)
    doc["name"] = f"num{n}{m}{scheme}{scalar}{int(linear)}{int(saturation)}"
    doc["codegen"] = {"scalar": scalar, "scheme": scheme}
    doc["controller"]["rho"] = 1 if linear else "7/10"
    doc["observer"]["iota"] = 0 if linear else f"-2/{2 * (n + m) + 1}"
    # the random samples' innovations reach 100: the equations, not the default limit (1)
    doc["observer"]["innovation_limit"] = False
    if saturation:
        doc["controller"]["u_min"] = "-3/2"
        doc["controller"]["u_max"] = 2
    return derive(parse_spec(doc))


def _random_sample(rng: random.Random, n: int, N: int):
    mag = lambda: rng.choice([-1, 1]) * 10 ** rng.uniform(-9, 2)  # noqa: E731
    x = [mag() for _ in range(N)]
    y = x[0] + mag()
    r = [x[i] + mag() if i < n else mag() for i in range(n + 1)]
    return x, y, r


@pytest.mark.parametrize("linear", [False, True])
@pytest.mark.parametrize(("n", "m", "scheme"), CASES)
@pytest.mark.parametrize("scalar", ["double", pytest.param("float", marks=pytest.mark.slow)])  # the fast tier: double
def test_step_matches_the_paper(tmp_path, n, m, scheme, linear, scalar):
    design = _design(n, m, scheme, scalar, linear, saturation=(n == 2))
    ctrl = build_shared(design, tmp_path)
    floats = lambda v: [float(a) for a in v]  # noqa: E731
    c, rho, ell, powers = floats(design.c), floats(design.rho), floats(design.ell), floats(design.varrho)
    psi0, ts = float(design.spec.psi0), float(design.spec.ts)
    sat = design.spec.controller
    u_min = None if sat.u_min is None else float(sat.u_min)
    u_max = None if sat.u_max is None else float(sat.u_max)
    bound = 1e-12 if scalar == "double" else 2e-5
    rng = random.Random(1000 * n + 10 * m + linear)
    compared = 0
    implicit = scheme == "implicit"
    for _ in range(300):
        x, y, r = _random_sample(rng, n, design.N)
        # the last applied u matters to the implicit scheme only; the explicit cases keep
        # their random stream (and samples) as they were
        u_last = rng.uniform(-1, 1) * (u_max or 1.0) if implicit else 0.0
        state = ctrl.new_state(x, u_last)
        # the C sees its own scalar type: evaluate Python on exactly those values
        x, u_last = list(state.xhat), state.u
        y, r = ctrl.real(y).value, [ctrl.real(v).value for v in r]
        u = ctrl.step(state, y, r)
        # float builds hold x̂_0 as xhat[0] + xhat0_lo (two floats; 0 in double)
        estimate = [state.xhat[0] + state.xhat0_lo, *state.xhat[1:]]
        if implicit:  # current order: the estimate from y and the last u, then the law on it
            x_ref = pe.observer_step(x, y, u_last, ell, powers, psi0, n, ts, scheme)
            law_at, fed = estimate, u_last
        else:
            law_at, fed = x, u
        u_ref = pe.law(law_at, r, c, rho, psi0, n, u_min, u_max)
        u_scale = (abs(r[n]) + sum(abs(c[i] * pe.sig(law_at[i] - r[i], rho[i])) for i in range(n)) + abs(law_at[n])) / abs(psi0)
        assert abs(u - u_ref) <= bound * u_scale, (u, u_ref)
        if not implicit:
            x_ref = pe.observer_step(x, y, u, ell, powers, psi0, n, ts, scheme)
        if scalar == "float" and scheme == "rk4" and not linear:
            # A later RK4 stage whose y − x̂_0 falls within float's round-off of zero makes
            # |e|^(kι+1) meaningless in float (the bound below can only cover stage 1):
            # leave such samples out, and require most samples to be compared.
            stages = pe.rk4_stage_errors(x, y, u, ell, powers, psi0, n, ts)
            if min(abs(e) for e in stages[1:]) < 1e-3 * (abs(y) + abs(x[0])):
                continue
        compared += 1
        scale = pe.magnitude(x, y, fed, ell, powers, psi0, n, ts, x_ref if implicit else None)
        if scheme == "rk4":  # four stages: the scale of the stage sums bounds the round-off
            scale = [s + abs(a - b) for s, a, b in zip(scale, x_ref, x)]
        # Near e = 0 the powers |e|^(kι+1) are ill-conditioned: the round-off of e itself
        # (eps·|y|, eps·|x̂_0|, and in RK4 of each stage's x̂_0) is amplified without bound.
        # That error belongs to the input, not to the code: bound it by evaluating the
        # paper's step at y moved by that round-off, and add the change to the scale.
        # Backward Euler's e also carries the round-off of z = y − Σ Ts^i·b_i, the sum of
        # every b_i's term: add them to what y is moved by.
        eps = 1.2e-7 if scalar == "float" else 2.3e-16
        dy = 8 * eps * (abs(y) + abs(x[0]) + ts * abs(x_ref[0] - x[0]) / ts)
        if implicit:
            dy += 8 * eps * sum(ts**i * (abs(x[i]) + (ts * abs(psi0 * fed) if i == n - 1 else 0.0)) for i in range(design.N))
        moved = [pe.observer_step(x, y + sign * dy, fed, ell, powers, psi0, n, ts, scheme) for sign in (-1, 1)]
        for j, (got, want, s) in enumerate(zip(estimate, x_ref, scale)):
            conditioning = max(abs(mv[j] - want) for mv in moved)
            assert abs(got - want) <= bound * 4 * s + conditioning, (j, got, want, s, conditioning)
        assert state.fault == 0 and state.u == u
    assert compared >= 200


def test_saturation_is_applied_before_the_observer(tmp_path):
    """The observer must be advanced with the applied (saturated) u, DESIGN.md §3."""
    design = _design(2, 3, "euler", "double", saturation=True)
    ctrl = build_shared(design, tmp_path)
    state = ctrl.new_state([0.0] * design.N)
    u = ctrl.step(state, 0.0, [10.0, 0.0, 0.0])  # far below r: the law wants a huge u
    assert u == 2.0
    expected = pe.observer_step([0.0] * 5, 0.0, 2.0, [float(v) for v in design.ell], [float(v) for v in design.varrho], 1.0, 2, 1e-3, "euler")
    assert list(state.xhat) == pytest.approx(expected, rel=1e-14, abs=1e-300)


def test_the_exp2log2_accuracy_the_header_states_holds(tmp_path):
    # POW_ACCURACY: relative error of exp2(a*log2(x)) up to about (|a*log2 x| + 2)*2^-52,
    # checked against powl over 1e-15..1e3 for the exponents of the bundled design and more.
    src = tmp_path / "acc.c"
    src.write_text(
        "#include <math.h>\n#include <stdio.h>\n"
        "int main(void) { const double as[] = {-2.0/15, 7.0/13, 7.0/10, 0.9, -0.3}; double worst = 0; unsigned i; long k;\n"
        "  for (i = 0; i < 5; ++i) for (k = 0; k <= 200000; ++k) {\n"
        "    double x = pow(10.0, -15.0 + 18.0 * k / 200000.0), y = as[i] * log2(x);\n"
        "    long double exact = powl((long double)x, (long double)as[i]);\n"
        "    double rel = (double)fabsl(((long double)exp2(y) - exact) / exact) / ((fabs(y) + 2) * 0x1p-52);\n"
        "    if (rel > worst) worst = rel; }\n"
        '  printf("%.3f\\n", worst); return 0; }\n'
    )
    run(["gcc", "-O2", "-std=c99", str(src), "-o", str(tmp_path / "acc"), "-lm"])
    assert float(run([str(tmp_path / "acc")])) <= 1.0
