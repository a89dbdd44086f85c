"""Inputs that used to escape as exit 3 or worse (issue 14, items 4 and 8): huge or endless
files, deep TOML, numbers whose exact form cannot be printed, out-of-range complex poles,
and values whose blanks the error message hid. Each must be exit 2 with one line."""

from __future__ import annotations

import random
import subprocess

import pytest
import tomli_w
from cli_process import RFTC
from hang_guard import HANG_S
from hypothesis import given, settings
from hypothesis import strategies as st
from spec_docs import EXAMPLE, minimal_doc, write

from rftc.cli import main

SPEC_LIMIT = 1 << 20  # the README's bound on a spec file


def _design(path, capsys) -> str:
    assert main(["design", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and captured.err.startswith("rftc design: "), captured.err
    return captured.err


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_endless_devices_end_fast_with_exit_2(device):
    # A subprocess with a time limit: before, /dev/zero read until the kernel killed rftc.
    done = subprocess.run([*RFTC, "design", device], capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "at most 1048576 bytes" in done.stderr, done.stderr


def test_spec_size_bound_is_exact(tmp_path, capsys):
    text = EXAMPLE.read_text(encoding="utf-8")
    pad = SPEC_LIMIT - len(text.encode()) - 1
    at_limit = tmp_path / "at.toml"
    at_limit.write_text(text + "#" + "x" * pad, encoding="utf-8")
    assert at_limit.stat().st_size == SPEC_LIMIT
    assert main(["design", str(at_limit)]) == 0
    over = tmp_path / "over.toml"
    over.write_text(text + "#" + "x" * (pad + 1), encoding="utf-8")
    capsys.readouterr()
    assert "SPEC: must be at most 1048576 bytes" in _design(over, capsys)


@pytest.mark.parametrize(
    ("tail", "rule"),
    [
        ("x = " + "[" * 600 + "]" * 600, "nest arrays or inline tables more than 32 deep"),
        ("x = " + "{ a = " * 600 + "1" + " }" * 600, "nest arrays or inline tables more than 32 deep"),
        ("x" + ".x" * 100_000 + " = 1", "key of more than 32 dotted parts"),  # tomllib: quadratic, ~40 GB
        ("[x" + ".x" * 100_000 + "]", "key of more than 32 dotted parts"),
        ("x = " + "1" * 5000, "integer of more than 4300 digits"),
    ],
)
def test_deep_or_long_toml_is_exit_2(tmp_path, capsys, tail, rule):
    path = tmp_path / "s.toml"
    path.write_text(EXAMPLE.read_text() + "\n" + tail + "\n")
    assert rule in _design(path, capsys)


def test_nesting_and_key_bounds_are_exact():
    from rftc.designer.errors import SpecError
    from rftc.designer.spec.text import parse_toml

    assert parse_toml("x = " + "[" * 32 + "]" * 32, "t")["x"] is not None
    assert parse_toml("x" + ".x" * 31 + " = 1", "t")
    for text in ("x = " + "[" * 33 + "]" * 33, "x" + ".x" * 32 + " = 1", "[x" + ".x" * 32 + "]"):
        with pytest.raises(SpecError):
            parse_toml(text, "t")


def _nesting(value) -> int:
    """Arrays and inline tables inside one another in what tomli_w writes for ``value``."""
    if isinstance(value, list):
        return 1 + max((_nesting(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((_nesting(v) for v in value.values()), default=0)
    return 0


def _table_nesting(table: dict, ctx) -> int:
    """The same for a table: tomli_w writes a dict reached through dicts as a [header], and
    a list of dicts it cannot inline as [[header]] tables (its own rule, asked of it here)."""
    from tomli_w._writer import is_aot, is_suitable_inline_table

    deepest = 0
    for v in table.values():
        if isinstance(v, dict):
            deepest = max(deepest, _table_nesting(v, ctx))
        elif is_aot(v) and not all(is_suitable_inline_table(t, ctx) for t in v):
            deepest = max(deepest, *(_table_nesting(t, ctx) for t in v))
        else:
            deepest = max(deepest, _nesting(v))
    return deepest


_NASTY = st.text(alphabet="ab.[]{}#'\"\\=,\n\t ", max_size=12)
_SCALARS = st.one_of(st.integers(), st.floats(allow_nan=False, allow_infinity=False), _NASTY, st.booleans())
_VALUES = st.recursive(_SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(_NASTY, inner, max_size=3)), max_leaves=12)
_DOCS = st.recursive(st.dictionaries(_NASTY, _VALUES, max_size=3), lambda inner: st.dictionaries(_NASTY, inner, max_size=3), max_leaves=6)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(_DOCS, st.booleans())
def test_the_nesting_scanner_counts_what_tomllib_nests(doc, multiline):
    """Strings full of brackets, dots, quotes and # must not count; containers must."""
    from tomli_w._writer import Context

    from rftc.designer.spec.text import structure

    text = tomli_w.dumps(doc, multiline_strings=multiline)
    deepest, _ = structure(text)
    assert deepest == _table_nesting(doc, Context(multiline, 4)), text


@pytest.mark.parametrize(
    "text",
    [
        "a = '''x[[[.{{'''\nb = 1\n",
        'a = """x\\"""[[[.{{ \n ]]]"""\nb = 1\n',
        'a = """x[""""\nb = 1\n',
        "a = 'x\\'\nb = [1.5, 2.5, 3.5]\n",
        '"a.b.c.d" = 1\n# [[[[ comment\n[t] # x.y.z\n',
    ],
)
def test_scanner_skips_every_kind_of_string_and_comment(text):
    import tomllib

    from rftc.designer.spec.text import structure

    tomllib.loads(text)  # each text is valid TOML
    assert structure(text)[0] <= 1 and structure(text)[1] == 1


def _observer_gains(values: list[str]) -> dict:
    doc = minimal_doc(2, 30)
    del doc["observer"]["poles"]
    doc["observer"]["gains"] = values
    doc["observer"]["iota"] = "-2/65"
    return doc


def test_numbers_whose_exact_form_is_unprintable_are_exit_2(tmp_path, capsys):
    rng = random.Random(1)
    cases = []
    doc = minimal_doc(2, 30)  # N = 32, omega = 1e-140: omega^32 = 1e-4480 (a 4481-digit denominator)
    doc["observer"]["poles"] = {"bandwidth": "1e-140"}
    doc["observer"]["iota"] = "-2/65"
    cases.append((doc, "observer.poles: gives a gain l_"))
    cases.append((_observer_gains([str(rng.randrange(10**149, 10**150)) for _ in range(32)]), "observer.gains[0]: must have at most 100 digits"))
    # 32 gains within every typed bound whose Routh array grows past 4000 digits by row 7
    fractions = [f"{rng.randrange(10**99, 10**100)}/{rng.randrange(10**99, 10**100)}e-50" for _ in range(32)]
    cases.append((_observer_gains(fractions), "observer.gains: gives a Routh array entry"))
    cases.append((_observer_gains(["1e" + "9" * 5000] + ["1"] * 31), "observer.gains[0]: exponent must be within"))
    for doc, message in cases:
        assert message in _design(write(doc, tmp_path / "s.toml"), capsys)


@pytest.mark.parametrize("pole", ["-1e-400+1j", "-1+1e-400j", "-1e301+1j", "-1+1e301j"])
def test_complex_poles_obey_the_magnitude_range(tmp_path, capsys, pole):
    doc = minimal_doc()
    doc["controller"]["poles"] = [pole, pole.replace("+", "-")]
    assert "controller.poles[0]: must be 0 or of magnitude within [1e-300, 1e300]" in _design(write(doc, tmp_path / "s.toml"), capsys)


@pytest.mark.parametrize(
    ("field", "value", "shown"),
    [
        ("name", "paper ", "got 'paper '"),
        ("name", " paper", "got ' paper'"),
        ("name", "pa\tper", "got 'pa\\tper'"),
        ("codegen.scalar", "float ", "got 'float '"),
    ],
)
def test_errors_show_blanks_the_user_cannot_see(tmp_path, capsys, field, value, shown):
    doc = minimal_doc()
    if field == "name":
        doc["name"] = value
    else:
        doc["codegen"] = {"scalar": value}
    assert _design(write(doc, tmp_path / "s.toml"), capsys).rstrip("\n").endswith(shown)
