"""The scheme registry: designer's update programs against textbook formulas and against
the reference's own integrators, the names every layer accepts, and bad names."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import casadi as ca
import pytest

from rftc.cli import build_parser, main
from rftc.designer import schemes
from rftc.designer.errors import EXIT_BAD_INPUT, SpecError
from rftc.designer.spec import SCHEMES as SPEC_SCHEMES
from rftc.designer.spec import load_spec
from rftc.pipeline import certified_design
from rftc.verification import reference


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
        elif isinstance(s, schemes.Assign):
            vectors[s.out] = [value(s.value, vectors, j) for j in range(len(x))]
        else:
            vectors[schemes.ESTIMATE] = [xj + value(s.value, vectors, j) for j, xj in enumerate(vectors[schemes.ESTIMATE])]
    return vectors[schemes.ESTIMATE]


def test_designer_and_reference_know_the_same_schemes():
    # the reference implements every scheme itself; a scheme added on one side only fails here
    assert set(schemes.SCHEMES) == set(reference.SCHEMES)
    assert SPEC_SCHEMES == tuple(schemes.SCHEMES)
    for name in schemes.SCHEMES:  # the CLI's --scheme accepts each (and nothing else: below)
        assert build_parser().parse_args(["generate", "s.toml", "-o", "out", "--scheme", name]).scheme == name


@pytest.mark.parametrize("name", sorted(schemes.SCHEMES))
def test_update_program_matches_the_reference_integrator(name):
    # a nonlinear right-hand side (a damped Duffing oscillator) and a coarse step, so
    # that a wrong stage or weight shows far above rounding
    def f(z):
        return [z[1], -z[0] * z[0] * z[0] - 0.5 * z[1] + 0.25 * z[2], -2 * z[2]]

    x0, ts = [0.8, -0.3, 1.1], 0.2
    sym = ca.SX.sym("x", 3)
    expected = ca.Function("phi", [sym], [reference.SCHEMES[name](lambda z: ca.vertcat(*f(z)), sym, ts)])(x0)
    got = run_program(schemes.SCHEMES[name], f, x0, ts)
    assert got == pytest.approx(list(expected.full().ravel()), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize(
    ("name", "evaluations", "growth"),
    [
        # one step of dx/dt = λx multiplies x by the scheme's stability polynomial R(z), z = λTs
        ("euler", 1, lambda z: 1 + z),
        ("rk4", 4, lambda z: 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24),
    ],
)
def test_textbook_schemes_exactly(name, evaluations, growth):
    scheme = schemes.get_scheme(name)
    assert scheme.evaluations == evaluations
    lam, ts, x0 = Fraction(-3, 2), Fraction(1, 10), Fraction(7, 5)
    assert run_program(scheme, lambda z: [lam * v for v in z], [x0], ts) == [growth(lam * ts) * x0]


def test_unknown_scheme_in_the_api_is_a_spec_error(example_path):
    with pytest.raises(SpecError, match=r"^codegen.scheme: must be one of euler, rk4, got implicit$") as exc:
        certified_design(example_path, scheme="implicit")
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
