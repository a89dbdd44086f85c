"""The target registry and the C99 target: lookup, the expression printer's parentheses,
and the state layout as the compiler sees it."""

from __future__ import annotations

import ctypes
import re

import pytest
from c_harness import STRICT, run, write
from fake_c import _H as FAKE_HEADER
from spec_docs import minimal_doc

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.errors import EXIT_BAD_INPUT, SpecError
from rftc.designer.schemes import Num, Product, Step, Sum, Vec
from rftc.designer.spec.model import load_spec, parse_spec
from rftc.designer.targets import get_target, target_names
from rftc.designer.targets.c99.printer import C99Printer
from rftc.designer.targets.c99.target import STATE_LAYOUT, STRICT_CFLAGS
from rftc.verification.harness.build import state_type


def test_registry_finds_the_c99_target_and_refuses_others(example_path):
    assert target_names() == ("c99", "cortex-m4f", "cortex-m7", "fmu", "python")
    c99 = get_target("c99")
    assert c99.strict_flags == STRICT_CFLAGS and c99.state_layout == STATE_LAYOUT
    design = derive(load_spec(example_path))
    assert generate_files(design, "c99") == generate_files(design)
    with pytest.raises(SpecError, match=r"^target: must be one of c99, cortex-m4f, cortex-m7, fmu, python, got cortex_m$") as exc:
        generate_files(design, target="cortex_m")
    assert exc.value.exit_code == EXIT_BAD_INPUT


@pytest.mark.parametrize(
    ("expr", "text"),
    [
        # C's + and * associate to the left, and floating point does not reassociate: a
        # right-nested sum or product keeps its parentheses, a left-nested one needs none
        (Sum(Sum(Vec("a"), Vec("b")), Vec("c")), "a[1] + b[1] + c[1]"),
        (Sum(Vec("a"), Sum(Vec("b"), Vec("c"))), "a[1] + (b[1] + c[1])"),
        (Product(Product(Vec("a"), Vec("b")), Vec("c")), "a[1] * b[1] * c[1]"),
        (Product(Vec("a"), Product(Vec("b"), Vec("c"))), "a[1] * (b[1] * c[1])"),
        (Sum(Vec("a"), Product(Num(2), Vec("b"))), "a[1] + 2 * b[1]"),
        (Product(Sum(Vec("a"), Vec("b")), Vec("c")), "(a[1] + b[1]) * c[1]"),
        (Product(Step("TS"), Vec("xhat")), "PAPER_TS_ * s->xhat[1]"),
        (Product(Step("HALF_TS"), Vec("k1")), "PAPER_HALF_TS_ * k1[1]"),
    ],
)
def test_c99_expressions_keep_the_tree(example_path, expr, text):
    assert C99Printer(derive(load_spec(example_path))).expression(expr, 1) == text


def _members(declarations: str, prefix: str) -> list[tuple[str, str, str | None]]:
    """(name, type, length macro) of each ``type name[LEN];`` in a struct body."""
    out = []
    for decl in filter(None, (d.strip() for d in re.sub(r"/\*.*?\*/", "", declarations).split(";"))):
        m = re.fullmatch(r"(.+?)\s+(\w+)(?:\[([\w@]+)\])?", decl)
        assert m, decl
        ctype, name, length = m.groups()
        out.append((name, "real" if ctype == f"{prefix}_real" else ctype, length))
    return out


def test_the_fake_c_declares_the_documented_layout():
    # tests/fake_c.py keeps its own struct, written from DESIGN.md §5; it must be the same one
    body = re.search(r"typedef struct \{(.*)\} @P@_state;", FAKE_HEADER).group(1)
    members = [(n, t, None if length is None else length.removeprefix("@U@_")) for n, t, length in _members(body, "@P@")]
    assert members == [(f.name, f.ctype, f.length) for f in STATE_LAYOUT]


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_ctypes_mirror_matches_the_compiler(tmp_path, scalar):
    # sizeof and every offsetof as gcc lays the struct out, against the ctypes mirror
    doc = minimal_doc(3, 2)
    doc["name"], doc["codegen"] = "lay", {"scalar": scalar}
    design = derive(parse_spec(doc))
    folder = write(design, tmp_path)
    header = (folder / "lay.h").read_text()
    body = re.search(r"typedef struct lay_state \{(.*?)\} lay_state;", header, re.S).group(1)
    assert [(n, t, None if length is None else length.removeprefix("LAY_")) for n, t, length in _members(body, "lay")] == [
        (f.name, f.ctype, f.length) for f in STATE_LAYOUT
    ]
    prints = "".join(f'    printf("%lu\\n", (unsigned long)offsetof(lay_state, {f.name}));\n' for f in STATE_LAYOUT)
    (folder / "probe.c").write_text(
        f'#include <stddef.h>\n#include <stdio.h>\n#include "lay.h"\nint main(void)\n{{\n    printf("%lu\\n", (unsigned long)sizeof(lay_state));\n{prints}    return 0;\n}}\n'
    )
    run(["gcc", *STRICT, "probe.c", "-o", "probe"], cwd=folder)
    size, *offsets = (int(v) for v in run(["./probe"], cwd=folder).split())
    real = ctypes.c_float if scalar == "float" else ctypes.c_double
    State = state_type(design.N, real)
    assert ctypes.sizeof(State) == size
    assert [getattr(State, f.name).offset for f in STATE_LAYOUT] == offsets
    assert State.xhat.size == design.N * ctypes.sizeof(real)


def test_generate_with_an_unknown_target_is_exit_2_and_writes_nothing(tmp_path, example_path, capsys):
    from rftc.cli import main

    out = tmp_path / "out"
    assert main(["generate", str(example_path), "-o", str(out), "--target", "fortran"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err == "rftc generate: target: must be one of c99, cortex-m4f, cortex-m7, fmu, python, got fortran" and not out.exists()
    with pytest.raises(SystemExit):
        main(["generate", "--help"])
    assert "c99, cortex-m4f, cortex-m7, fmu, python" in capsys.readouterr().out
