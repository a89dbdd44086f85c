"""``rftc new --order N --disturbance-order M``: a spec that certifies for every N, M <= 4,
and errors about a value out of range that name a value that works (checked by using it)."""

from __future__ import annotations

import argparse
import subprocess
from fractions import Fraction

import pytest

from rftc.cli import STARTER_MAX_ORDER, _dispatch, main, starter_text
from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.errors import SpecError
from rftc.designer.powers import iota_conditions, valid_iota
from rftc.designer.spec.model import parse_spec_text
from rftc.designer.symbolic import display
from rftc.designer.targets.c99.target import STRICT_CFLAGS
from rftc.output.writer import count_files
from rftc.verification.harness.files import write_tree

ORDERS = [(n, m) for n in range(1, STARTER_MAX_ORDER + 1) for m in range(1, STARTER_MAX_ORDER + 1)]


@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_the_starter_of_every_order_is_a_certified_design(n, m):
    design = derive(parse_spec_text(starter_text("s", "s.toml", n, m), "starter"))
    assert (design.n, design.m) == (n, m)
    assert design.certified and all(c.holds for c in design.conditions)
    assert not design.is_linear  # the starter is a finite-time design, not the baseline


def test_the_valid_iota_meets_every_rule_where_the_papers_value_does():
    # -2/(2N+1) is the paper's -2/9 at N = 4 and lies inside (-1/N, 0] with p even, q odd for any N
    assert valid_iota(4) == Fraction(-2, 9)
    for big_n in range(1, 40):
        assert all(c.holds for c in iota_conditions(valid_iota(big_n), big_n, relax_parity=False))


def test_an_iota_out_of_range_names_a_value_that_works(tmp_path):
    text = starter_text("s", "s.toml", 3, 2).replace('iota = "-2/11"', 'iota = "-2/9"')  # the n = 2 default after editing n
    with pytest.raises(SpecError) as err:
        parse_spec_text(text, "s")
    message = str(err.value)
    assert message.startswith("observer.iota: must lie in (-1/5, 0]") and "e.g. -2/11" in message
    named = message.split("e.g. ")[1].split(")")[0]
    assert derive(parse_spec_text(text.replace('iota = "-2/9"', f'iota = "{named}"'), "s")).certified


def test_a_rho_out_of_range_names_a_value_that_works():
    text = starter_text("s", "s.toml").replace('rho = "9/10"', 'rho = "11/10"')
    with pytest.raises(SpecError, match=r"controller.rho: must lie in \(0, 1\].*e\.g\. 9/10"):
        parse_spec_text(text, "s")


@pytest.mark.parametrize("argv", [["--order", "5"], ["--order", "0"], ["--disturbance-order", "9"]])
def test_an_order_out_of_range_is_exit_2_naming_a_valid_one(tmp_path, capsys, argv):
    path = tmp_path / "s.toml"
    assert main(["new", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert f"from 1 to {STARTER_MAX_ORDER} (e.g. 2)" in err and not path.exists()


def test_new_writes_the_orders_asked_for(tmp_path):
    path = tmp_path / "s.toml"
    assert main(["new", str(path), "--order", "4", "--disturbance-order", "3"]) == 0
    spec = parse_spec_text(path.read_text(), "s")
    assert (spec.n, spec.m) == (4, 3)


def test_powers_above_four_print_as_superscripts_not_dots():
    import sympy

    w = sympy.Symbol("omega_o")
    assert display(5 * w**5) == "5·ω_o⁵"
    assert display(w**12 + 3 * w) == "ω_o¹² + 3·ω_o"


def test_the_design_command_prints_no_double_dot_for_n3_m2(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(starter_text("s", str(path), 3, 2))  # the observer's poles in bandwidth form: l_5 = ω_o⁵
    assert main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    assert "l_5 = " in out and "··" not in out


def test_one_file_is_one_file():
    assert (count_files(1), count_files(0), count_files(3)) == ("1 file", "0 files", "3 files")


def _interrupted(**fields) -> argparse.Namespace:
    def func(_args):
        raise KeyboardInterrupt

    return argparse.Namespace(func=func, spec="s.toml", **fields)


def test_ctrl_c_is_exit_130_and_names_resume_where_the_command_has_it(capsys):
    assert _dispatch(_interrupted(resume=False), "rftc sweep") == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0] and "interrupted" in err[0]
    assert _dispatch(_interrupted(), "rftc build") == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" not in err[0]


@pytest.mark.parametrize(("n", "m"), ORDERS)
def test_the_starter_of_every_order_generates_c_that_compiles_strictly(tmp_path, n, m):
    # rftc design is covered above; this is rftc generate's half, the C under the strict
    # flags the verification compiles with
    design = derive(parse_spec_text(starter_text(f"s{n}{m}", "s.toml", n, m), "starter"))
    write_tree(tmp_path, generate_files(design))
    done = subprocess.run(["gcc", *STRICT_CFLAGS, "-c", f"s{n}{m}.c", "-o", "x.o"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.slow  # one whole verify (two compiles, the reference, every check)
def test_the_largest_starter_verifies(tmp_path):
    # n = m = 4, the representative furthest from the bundled example: every check passes
    path = tmp_path / "s44.toml"
    path.write_text(starter_text("s44", "s44.toml", 4, 4))
    assert main(["verify", str(path)]) == 0
