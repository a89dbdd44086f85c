"""The layer contract (application -> verification -> designer, never back) must be able to fail.

Lint, format, the contract itself and mypy --strict on designer run in .ci/run (``.ci/lint``),
not here: inside pytest they only made every run of the suite slower. What stays is the
check of the check: a copy of the tree with one upward import must break the contract."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = ROOT / ".ci" / "lint"


@pytest.mark.parametrize(
    ("module", "back_edge"),
    [("designer/_probe_back_edge.py", "from rftc.verification import plants"), ("verification/_probe_back_edge.py", "from rftc import cli")],
)
def test_a_back_edge_breaks_the_layer_contract(module, back_edge, tmp_path):
    """The contract must be able to fail: a copy of the tree with one upward import."""
    tree = tmp_path
    subprocess.run(["cp", "-r", "app", "designer", "verification", "templates", "pyproject.toml", ".ci", str(tree)], cwd=ROOT, check=True)
    (tree / module).write_text(textwrap.dedent(f'"""probe"""\n\n{back_edge}  # noqa: F401\n'))
    done = subprocess.run(["bash", str(tree / ".ci" / "lint"), sys.executable], capture_output=True, text=True, cwd=tree)
    assert done.returncode != 0
    assert "BROKEN" in done.stdout or "broken" in done.stdout, done.stdout[-2000:]


@pytest.mark.slow  # a copy of the tree and one .ci/lint run each
@pytest.mark.parametrize("package", ["designer", "verification"])
def test_a_cycle_inside_a_lower_package_breaks_the_acyclic_contract(package, tmp_path):
    """acyclic_siblings names only ``rftc``: it must still see a cycle between two modules of
    rftc.designer or rftc.verification (and so of any room below them)."""
    tree = tmp_path
    subprocess.run(["cp", "-r", "app", "designer", "verification", "templates", "pyproject.toml", ".ci", str(tree)], cwd=ROOT, check=True)
    for me, other in (("_probe_a", "_probe_b"), ("_probe_b", "_probe_a")):
        (tree / package / f"{me}.py").write_text(f'"""probe"""\n\nfrom rftc.{package} import {other}  # noqa: F401\n')
    done = subprocess.run(["bash", str(tree / ".ci" / "lint"), sys.executable], capture_output=True, text=True, cwd=tree)
    assert done.returncode != 0
    assert "2 kept, 1 broken" in done.stdout and f"No cycles are allowed in rftc.{package}." in done.stdout, done.stdout[-2000:]
