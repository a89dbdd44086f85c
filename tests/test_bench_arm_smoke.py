"""CI smoke test of bench/arm_plant_step.py: tiny sizes, the table's shape, never timings."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hang_guard import HANG_S

pytestmark = pytest.mark.slow  # the benchmarks' smoke runs: scripts, not the package; seconds each

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("cc") is None, reason="the benchmark compiles the plant's C with cc")
def test_arm_plant_bench_prints_one_finite_row_per_substeps():
    proc = subprocess.run([sys.executable, "bench/arm_plant_step.py", "--smoke", "--substeps", "1,2"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line.strip("|").split("|") for line in proc.stdout.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [int(r[0]) for r in rows] == [1, 2]
    for r in rows:
        instructions, trig = int(r[1]), int(r[2])
        assert instructions > trig > 0
        assert math.isfinite(float(r[4].split()[0])) and 0 <= float(r[5]) < 1e-6  # an RK4 step of 1e-4 s is accurate


@pytest.mark.skipif(shutil.which("cc") is None, reason="the benchmark compiles the loops' C with cc")
def test_joints_robustness_bench_prints_a_finite_row():
    proc = subprocess.run([sys.executable, "bench/joints_robustness_cost.py", "--smoke"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line.strip("|").split("|") for line in proc.stdout.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [int(r[0]) for r in rows] == [14]
    assert all(0 < float(v) < 10 for v in rows[0][1:])
