"""The scheme registry: designer's update programs against textbook formulas and against
the reference's own integrators, the names every layer accepts, and bad names."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
import scipy.optimize

from rftc.cli import build_parser, main
from rftc.designer import schemes
from rftc.designer.errors import EXIT_BAD_INPUT, SpecError
from rftc.designer.spec.model import SCHEMES as SPEC_SCHEMES
from rftc.designer.spec.model import load_spec
from rftc.pipeline import certified_design
from rftc.verification.reference import law as reference


def solve_stage(f, at: list, h) -> list:
    """k = f(at + h·k): exactly for an affine f (two evaluations fix it, Fractions stay exact),
    else by scipy's root finder."""
    if all(isinstance(v, Fraction) for v in at):
        size = len(at)
        base = f(at)  # F(k) = f(at + h·k) is affine: F(k) = base + J·h·k, J from unit steps
        cols = [[fj - bj for fj, bj in zip(f([a + (h if i == j else 0) for i, a in enumerate(at)]), base)] for j in range(size)]
        # (I − J·h)·k = base, J·h = cols/h·h: solve by Gauss–Jordan in Fractions
        m = [[(1 if i == j else 0) - cols[j][i] for j in range(size)] + [base[i]] for i in range(size)]
        for c in range(size):
            pivot = next(r for r in range(c, size) if m[r][c] != 0)
            m[c], m[pivot] = m[pivot], m[c]
            m[c] = [v / m[c][c] for v in m[c]]
            for r in range(size):
                if r != c:
                    m[r] = [a - m[r][c] * b for a, b in zip(m[r], m[c])]
        return [row[-1] for row in m]
    root = scipy.optimize.fsolve(lambda k: np.array(f([a + h * kj for a, kj in zip(at, k)])) - k, np.array(f(at)), xtol=1e-14)
    return list(root)


def run_program(scheme: schemes.Scheme, f, x: list, ts):
    """Interpret a scheme's update program on plain numbers (Fractions stay exact)."""
    step = {schemes.TS: ts} | {c.key: ts * c.factor for c in scheme.constants}

    def value(e: schemes.Expr, vectors: dict, j: int):
        if isinstance(e, schemes.Vec):
            return vectors[e.name][j]
        if isinstance(e, schemes.Step):
            return step[e.key]
        if isinstance(e, schemes.Num):
            return e.value
        left, right = value(e.left, vectors, j), value(e.right, vectors, j)
        return left + right if isinstance(e, schemes.Sum) else left * right

    vectors = {schemes.ESTIMATE: list(x)}
    for s in scheme.update:
        if isinstance(s, schemes.Evaluate):
            vectors[s.out] = list(f(vectors[s.at]))
        elif isinstance(s, schemes.Solve):
            vectors[s.out] = solve_stage(f, vectors[s.at], step[s.step.key])
        elif isinstance(s, schemes.Assign):
            vectors[s.out] = [value(s.value, vectors, j) for j in range(len(x))]
        else:
            vectors[schemes.ESTIMATE] = [xj + value(s.value, vectors, j) for j, xj in enumerate(vectors[schemes.ESTIMATE])]
    return vectors[schemes.ESTIMATE]


def test_designer_and_reference_know_the_same_schemes():
    # the reference implements every scheme itself; a scheme added on one side only fails here
    assert set(schemes.SCHEMES) == set(reference.SCHEMES)
    assert SPEC_SCHEMES == tuple(schemes.SCHEMES)
    for name, scheme in schemes.SCHEMES.items():  # and take the samples in the same order
        assert scheme.order == reference.SCHEMES[name].order
        assert scheme.law_after_observe == reference.SCHEMES[name].law_after_observe
    for name in schemes.SCHEMES:  # the CLI's --scheme accepts each (and nothing else: below)
        assert build_parser().parse_args(["generate", "s.toml", "-o", "out", "--scheme", name]).scheme == name


@pytest.mark.parametrize("name", sorted(reference.EXPLICIT))
def test_update_program_matches_the_reference_integrator(name):
    # a nonlinear right-hand side (a damped Duffing oscillator) and a coarse step, so
    # that a wrong stage or weight shows far above rounding
    def f(z):
        return [z[1], -z[0] * z[0] * z[0] - 0.5 * z[1] + 0.25 * z[2], -2 * z[2]]

    x0, ts = [0.8, -0.3, 1.1], 0.2
    sym = ca.SX.sym("x", 3)
    expected = ca.Function("phi", [sym], [reference.EXPLICIT[name](lambda z: ca.vertcat(*f(z)), sym, ts)])(x0)
    got = run_program(schemes.SCHEMES[name], f, x0, ts)
    assert got == pytest.approx(list(expected.full().ravel()), rel=1e-13, abs=1e-15)


def test_implicit_program_is_backward_euler_on_a_nonlinear_system():
    # the textbook definition x⁺ = x + Ts·f(x⁺), on the damped Duffing oscillator
    def f(z):
        return [z[1], -z[0] * z[0] * z[0] - 0.5 * z[1] + 0.25 * z[2], -2 * z[2]]

    x0, ts = [0.8, -0.3, 1.1], 0.2
    x1 = run_program(schemes.get_scheme("implicit"), f, x0, ts)
    assert np.array(x1) == pytest.approx(np.array(x0) + ts * np.array(f(x1)), abs=1e-13)
    assert np.abs(np.array(x1) - np.array(x0) - ts * np.array(f(x0))).max() > 1e-2  # not forward Euler


@pytest.mark.parametrize(
    ("name", "evaluations", "growth"),
    [
        # one step of dx/dt = λx multiplies x by the scheme's stability function R(z), z = λTs
        ("euler", 1, lambda z: 1 + z),
        ("rk4", 4, lambda z: 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24),
        ("implicit", 0, lambda z: 1 / (1 - z)),
    ],
)
def test_textbook_schemes_exactly(name, evaluations, growth):
    scheme = schemes.get_scheme(name)
    assert scheme.evaluations == evaluations
    lam, ts, x0 = Fraction(-3, 2), Fraction(1, 10), Fraction(7, 5)
    assert run_program(scheme, lambda z: [lam * v for v in z], [x0], ts) == [growth(lam * ts) * x0]


def test_unknown_scheme_in_the_api_is_a_spec_error(example_path):
    with pytest.raises(SpecError, match=r"^codegen.scheme: must be one of euler, rk4, implicit, got bdf2$") as exc:
        certified_design(example_path, scheme="bdf2")
    assert exc.value.exit_code == EXIT_BAD_INPUT
    spec = load_spec(example_path)
    with pytest.raises(SpecError, match="codegen.scheme"):
        dataclasses.replace(spec.codegen, scheme="rk45")
    with pytest.raises(SpecError, match="codegen.scalar"):
        dataclasses.replace(spec.codegen, scalar="half")


def test_unknown_scheme_on_the_command_line_is_exit_2(example_path, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main(["generate", str(example_path), "-o", str(out), "--scheme", "rk45"])
    assert exc.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheme" in err and "rk45" in err
    assert not out.exists()
