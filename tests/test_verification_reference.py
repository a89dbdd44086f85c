"""The CasADi reference against eq. (11)/(12) written out by hand for small cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec
from rftc.verification.plants.chain import chain_plant
from rftc.verification.reference.law import ReferenceController, controller_functions
from rftc.verification.reference.loop import CHUNK, STOP_CHECK, Signals, simulate
from rftc.verification.reference.step import loop_step


def _design(n: int, m: int, **changes):
    doc = minimal_doc(n, m)
    for section, values in changes.items():
        doc.setdefault(section, {}).update(values)
    return derive(parse_spec(doc))


def _sig(z: float, a: float) -> float:
    return math.copysign(abs(z) ** a, z)


def _call(ref: ReferenceController, which: str, *args):
    out = controller_functions(ref.structure)[which](*args, np.asarray(ref.params))
    return [np.asarray(o).ravel() for o in out] if isinstance(out, tuple) else np.asarray(out).ravel()


def test_observer_and_law_match_the_equations_for_n2_m1():
    d = _design(2, 1, controller={"u_min": -50, "u_max": 50})
    ref = ReferenceController.from_design(d)
    ell, pw, c, rho = (list(map(float, v)) for v in (d.ell, d.varrho, d.c, d.rho))
    psi0, ts = float(d.spec.psi0), float(d.spec.ts)
    xh, y, r = np.array([0.3, -1.2, 0.8]), 0.25, np.array([0.1, 0.4, -2.0])
    u = psi0**-1 * (r[2] - c[0] * _sig(xh[0] - r[0], rho[0]) - c[1] * _sig(xh[1] - r[1], rho[1]) - xh[2])
    e = y - xh[0]
    f = np.array([xh[1] + ell[0] * _sig(e, pw[0]), xh[2] + psi0 * u + ell[1] * _sig(e, pw[1]), ell[2] * _sig(e, pw[2])])
    u_ref, x_next = _call(ref, "step", xh, 0.0, y, r)
    assert u_ref[0] == pytest.approx(u, rel=1e-14)
    assert x_next == pytest.approx(xh + ts * f, rel=1e-14)  # forward Euler, u_k applied
    assert _call(ref, "law", xh, r)[0] == pytest.approx(u, rel=1e-14)


def test_saturation_and_the_sign_of_sig():
    d = _design(1, 1, controller={"u_min": -2, "u_max": 3})
    ref = ReferenceController.from_design(d)
    assert _call(ref, "law", np.array([-100.0, 0.0]), np.array([0.0, 0.0]))[0] == 3.0
    assert _call(ref, "law", np.array([100.0, 0.0]), np.array([0.0, 0.0]))[0] == -2.0
    # Negative error under a fractional power: sig(−8)^(1/3) is −2, not NaN.
    d = _design(1, 1, controller={"rho": "1/3", "poles": [-1]})
    ref = ReferenceController.from_design(d)
    assert _call(ref, "law", np.array([8.0, 0.0]), np.array([0.0, 0.0]))[0] == pytest.approx(-2.0)
    assert _call(ref, "law", np.array([0.0, 0.0]), np.array([0.0, 0.0]))[0] == 0.0


def test_rk4_of_the_linear_observer_is_the_fourth_order_taylor_map():
    # With ι = 0 and y, u held, the observer is ż = A z + b; RK4 is exactly
    # z + (Σ_{j=1..4} (hA)^j/j!) (z + A⁻¹b), which we compare against expm's Taylor series.
    d = _design(2, 2, observer={"iota": 0}, controller={"rho": 1}, codegen={"scheme": "rk4"})
    ref = ReferenceController.from_design(d)
    ell, psi0, h = [float(v) for v in d.ell], float(d.spec.psi0), float(d.spec.ts)
    big_n = 4
    a = np.diag(np.ones(big_n - 1), 1)
    a[:, 0] -= ell
    y, u = 0.4, 0.9
    b = np.array(ell) * y
    b[1] += psi0 * u
    z = np.array([0.1, -0.3, 2.0, 0.5])
    series = sum(np.linalg.matrix_power(h * a, j) / math.factorial(j) for j in range(1, 5))
    expected = z + series @ (z + np.linalg.solve(a, b))
    assert _call(ref, "observe", z, y, u) == pytest.approx(expected, rel=1e-12, abs=1e-14)
    exact = expm(h * a) @ (z + np.linalg.solve(a, b)) - np.linalg.solve(a, b)
    assert _call(ref, "observe", z, y, u) == pytest.approx(exact, rel=1e-6)  # RK4 ≈ exact at this h


def test_closed_loop_sample_order():
    # Sample 0: x̂_0 = (y_0, 0, …), u_0 = law(x̂_0, r_0); x̂_1 uses y_0 and the applied u_0.
    d = _design(2, 1, controller={"u_max": "0.5"})
    ref = ReferenceController.from_design(d)
    plant = chain_plant(2, d.spec.ts, d.spec.psi0, (0.3,), (0.2, 0.1))
    t = np.arange(5) * float(d.spec.ts)
    r = np.column_stack([np.full(5, 1.0), np.zeros(5), np.zeros(5)])
    traj = simulate(ref, plant, Signals(t, r, np.zeros(5)))
    assert list(traj.xhat[0]) == [0.2, 0.0, 0.0]
    u0, x1 = _call(ref, "step", traj.xhat[0], 0.0, 0.2, r[0])
    assert traj.u[0] == u0[0] == 0.5  # saturated: the law asks for more than u_max
    assert traj.xhat[1] == pytest.approx(x1, rel=1e-15)
    assert traj.y[1] == traj.x[1, 0]


def test_structure_cache_serves_both_designs():
    a = ReferenceController.from_design(_design(2, 3))
    b = ReferenceController.from_design(_design(2, 3, controller={"poles": {"bandwidth": 12}}))
    assert a.structure == b.structure and a.params != b.params
    assert controller_functions(a.structure) is controller_functions(b.structure)


def _step_by_step(ref: ReferenceController, plant, signals: Signals) -> np.ndarray:
    """The loop one sample per CasADi call with plain arguments: no chunks, no buffers."""
    step = loop_step(plant.model, ref.structure)
    y0 = plant.output(np.asarray(plant.x0))
    z = np.array([*plant.x0, *ref.initial_state(y0), 0.0])  # u_prev = 0; an ideal sensor: no delay line
    rows = []
    for k in range(signals.samples):
        sig_k = np.array([*signals.r[k], signals.t[k], signals.load[k], 0.0])  # ν_k = 0: no noise
        z_next, out = step(z, sig_k, np.asarray(plant.params), np.asarray(ref.params))
        rows.append(np.asarray(out).ravel())
        z = np.asarray(z_next).ravel()
    return np.array(rows)


def test_chunked_zero_copy_run_is_the_step_by_step_loop_bit_for_bit():
    # 2.5 chunks and a load switched on mid-run: the carried state, the padding of the
    # last chunk and the buffers' bindings all show in a bit-for-bit comparison.
    d = _design(2, 2, controller={"u_max": "3"})
    ref = ReferenceController.from_design(d)
    plant = chain_plant(2, d.spec.ts, d.spec.psi0, (0.3,), (0.2, 0.1))
    samples = int(2.5 * CHUNK)
    t = np.arange(samples) * float(d.spec.ts)
    r = np.column_stack([np.sin(t), np.cos(t), -np.sin(t)])
    load = np.where(np.arange(samples) > 120, 0.4, 0.0)
    traj = simulate(ref, plant, Signals(t, r, load))
    rows = _step_by_step(ref, plant, Signals(t, r, load))
    nx, big_n = plant.model.nx, ref.structure.N
    assert np.array_equal(traj.x, rows[:, :nx]) and np.array_equal(traj.xhat, rows[:, nx : nx + big_n])
    assert np.array_equal(traj.y, rows[:, nx + big_n]) and np.array_equal(traj.u, rows[:, nx + big_n + 1])


def test_a_stopped_run_is_the_prefix_of_the_whole_run():
    d = _design(2, 1)
    ref = ReferenceController.from_design(d)
    plant = chain_plant(2, d.spec.ts, d.spec.psi0, (0.3,), (0.2, 0.1))
    samples = 3 * STOP_CHECK * CHUNK + 7
    t = np.arange(samples) * float(d.spec.ts)
    signals = Signals(t, np.column_stack([np.ones(samples), np.zeros(samples), np.zeros(samples)]), np.zeros(samples))
    whole = simulate(ref, plant, signals)
    seen = []

    def stop(block) -> bool:
        seen.append((block.t[0], block.t.size))
        return len(seen) == 2

    part = simulate(ref, plant, signals, stop)
    block = STOP_CHECK * CHUNK
    assert seen == [(t[0], block), (t[block], block)]  # consecutive blocks, each seen once
    assert part.t.size == 2 * block and np.array_equal(part.x, whole.x[: 2 * block]) and np.array_equal(part.u, whole.u[: 2 * block])
    assert simulate(ref, plant, signals, lambda b: False).t.size == samples


def test_backward_euler_of_the_linear_observer_is_one_linear_solve():
    # ι = 0: ż = A z + b with y, u held, so x⁺ = x + h·(A x⁺ + b) is (I − hA)⁻¹(x + h·b)
    d = _design(2, 2, observer={"iota": 0}, controller={"rho": 1}, codegen={"scheme": "implicit"})
    ref = ReferenceController.from_design(d)
    ell, psi0, h = [float(v) for v in d.ell], float(d.spec.psi0), float(d.spec.ts)
    a = np.diag(np.ones(3), 1)
    a[:, 0] -= ell
    y, u = 0.4, 0.9
    b = np.array(ell) * y
    b[1] += psi0 * u
    z = np.array([0.1, -0.3, 2.0, 0.5])
    expected = np.linalg.solve(np.eye(4) - h * a, z + h * b)
    assert _call(ref, "observe", z, y, u) == pytest.approx(expected, rel=1e-13, abs=1e-15)


def test_backward_euler_of_the_finite_time_observer_solves_its_equations():
    import paper_equations as pe

    d = _design(2, 3, codegen={"scheme": "implicit"})
    ref = ReferenceController.from_design(d)
    ell, pw, psi0, h = [float(v) for v in d.ell], [float(v) for v in d.varrho], float(d.spec.psi0), float(d.spec.ts)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.normal(size=5) * np.array([1, 3, 10, 30, 100])
        y, u = x[0] + rng.choice([-1, 1]) * 10 ** rng.uniform(-12, 0), rng.normal()
        got = _call(ref, "observe", x, y, u)
        want = pe.backward_euler(list(x), y, u, ell, pw, psi0, 2, h)  # Brent on g, written apart
        scale = pe.magnitude(list(x), y, u, ell, pw, psi0, 2, h, want)
        assert np.all(np.abs(got - want) <= 1e-11 * np.array(scale)), (got, want)
        # and x⁺ = x + h·f(x⁺, y, u), eq. (11) at the new estimate
        assert got == pytest.approx(x + h * np.array(pe.observer_rhs(list(got), y, u, ell, pw, psi0, 2)), rel=1e-9, abs=1e-12)


def test_current_order_corrects_with_y_before_the_law_acts():
    # implicit: x̂_k = Φ(x̂_{k−1}, y_k, u_{k−1}), u_k = law(x̂_k); the trajectory records x̂_k
    d = _design(2, 1, controller={"u_max": "0.5"}, codegen={"scheme": "implicit"})
    ref = ReferenceController.from_design(d)
    plant = chain_plant(2, d.spec.ts, d.spec.psi0, (0.3,), (0.2, 0.1))
    t = np.arange(5) * float(d.spec.ts)
    r = np.column_stack([np.full(5, 1.0), np.zeros(5), np.zeros(5)])
    traj = simulate(ref, plant, Signals(t, r, np.zeros(5)))
    x0 = _call(ref, "observe", np.array([0.2, 0.0, 0.0]), 0.2, 0.0)  # from init(y_0), u = 0
    assert traj.xhat[0] == pytest.approx(x0, rel=1e-15)
    assert traj.u[0] == _call(ref, "law", x0, r[0])[0] == 0.5
    x1 = _call(ref, "observe", traj.xhat[0], traj.y[1], traj.u[0])  # y_1 and the applied u_0
    assert traj.xhat[1] == pytest.approx(x1, rel=1e-15)
    u1, x1_step = _call(ref, "step", traj.xhat[0], traj.u[0], traj.y[1], r[1])
    assert x1_step == pytest.approx(x1, rel=1e-15) and u1[0] == traj.u[1]
