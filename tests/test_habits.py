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
