"""CI smoke tests of bench/python_binding.py and bench/cortex_m4f.py: tiny sizes, the tables'
shape and finite positive numbers; never a timing, a ratio or a goal's outcome."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hang_guard import HANG_S
from test_target_cortex import MISSING

pytestmark = pytest.mark.slow  # the benchmarks' smoke runs: scripts, not the package; seconds each

ROOT = Path(__file__).resolve().parents[1]


def _bench(script: str) -> str:
    proc = subprocess.run([sys.executable, f"bench/{script}", "--smoke"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def _rows(text: str, heading: str) -> list[list[str]]:
    """Rows under the table whose title starts with ``heading``, split on runs of 2+ spaces."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    rows = []
    for line in lines[start + 3 :]:
        if not line.strip():
            break
        rows.append([cell for cell in line.split("  ") if cell.strip()])
    return rows


def _positive(cell: str) -> bool:
    value = float(cell)
    return math.isfinite(value) and value > 0


def test_python_binding_bench_prints_both_tables():
    out = _bench("python_binding.py")
    calls = _rows(out, "## 1. one call per sample")
    assert [row[0].strip()[:2] for row in calls] == ["a.", "b.", "c.", "d.", "e."]
    for row in calls:
        cells = [c.strip() for c in row[1:]]
        if row[0].startswith("d.") and cells[0] == "nan":
            continue  # cffi is not installed: the row says so
        assert all(_positive(c) for c in cells[::2]), row  # the ns columns
    runs = _rows(out, "## 2. Controller.run")
    assert len(runs) == 2 and all(_positive(c) for row in runs for c in row[1:]) and len(runs[0]) == 7
    assert "Controller.run >= 1e+07 steps/s" in out


@pytest.mark.skipif(bool(MISSING) and not os.environ.get("RFTC_REQUIRE_ARM"), reason="needs the ARM toolchain and qemu-system-arm (.ci/run installs them)")
def test_cortex_m4f_bench_prints_sizes_and_instruction_counts():
    out = _bench("cortex_m4f.py")
    sizes = _rows(out, "## 1. flash")
    counts = _rows(out, "## 2. instructions per step")
    labels = [(row[0].strip(), row[1].strip()) for row in counts]
    assert labels == [("paper FT (2,3)", "float"), ("paper FT (2,3)", "double"), ("paper GPI (2,3)", "float"), ("paper GPI (2,3)", "double")]
    assert [(row[0].strip(), row[1].strip()) for row in sizes] == labels
    for row in counts:
        assert all(_positive(c) for c in row[2:8]), row
    for row in sizes:
        assert all(_positive(c) for c in row[2:7]) and row[-1].strip() == "0", row  # data + bss: no globals
    assert out.count("[met]") + out.count("[NOT met]") == 4
