"""Commands that do not need sympy (or CasADi) do not pay for importing them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBE = """
import sys
from rftc.cli import main
code = main(sys.argv[1:])
heavy = sorted(m for m in ("sympy", "casadi", "control", "matplotlib") if m in sys.modules)
print(code, ",".join(heavy))
"""


def _loaded(*argv: str) -> tuple[int, set[str]]:
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, cwd=ROOT, check=True)
    code, _, heavy = done.stdout.strip().rpartition("\n")[2].partition(" ")
    return int(code), set(filter(None, heavy.split(",")))


def test_generate_loads_neither_sympy_nor_casadi(tmp_path):
    code, heavy = _loaded("generate", "examples/paper-manipulator.toml", "-o", str(tmp_path / "c"))
    assert code == 0 and heavy == set(), heavy


def test_design_loads_sympy_for_a_bandwidth_form_but_not_casadi():
    code, heavy = _loaded("design", "examples/paper-manipulator.toml")
    assert code == 0 and heavy == {"sympy"}, heavy


def test_design_by_poles_loads_no_sympy(tmp_path):
    from spec_docs import minimal_doc, write

    doc = minimal_doc()
    doc["controller"]["poles"] = [-10, -11]
    doc["observer"]["poles"] = [-40, -41, -42, -43, -44]
    path = write(doc, tmp_path / "poles.toml")
    code, heavy = _loaded("design", str(path), "--json")
    assert code == 0 and heavy == set(), heavy
