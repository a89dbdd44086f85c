"""CI smoke test of bench/sweep_throughput.py: tiny sizes, the table's shape, never timings.

Run by path, as a user would; only that every row is there and every number is finite and
positive is checked: no rate, no ratio, no goal outcome is asserted.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hang_guard import HANG_S

pytestmark = pytest.mark.slow  # the benchmarks' smoke runs: scripts, not the package; seconds each

ROOT = Path(__file__).resolve().parents[1]


def test_sweep_throughput_smoke_prints_every_table():
    proc = subprocess.run([sys.executable, "bench/sweep_throughput.py", "--smoke"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert re.search(r"^# machine : .+, \d+ cores", out, re.M)
    one = out.split("## 1.", 1)[1].split("## 2.", 1)[0].strip().splitlines()[1:]  # below the heading line
    assert one[0].split()[:2] == ["runs", "samples/run"]
    assert one[1].split()[:2] == ["4", "22500"]  # 4 runs of 2.25 s at Ts = 1e-4 s
    assert all(math.isfinite(float(v)) and float(v) > 0 for v in one[1].split())
    two = out.split("## 2.", 1)[1].split("ratio", 1)[0].strip().splitlines()[2:]
    assert two and all(len(r.split()) == 4 and all(float(v) > 0 for v in r.split()) for r in two)
    goals = out.split("## goals", 1)[1].strip().splitlines()
    assert len(goals) == 2 and all(re.match(r"\[(met|NOT met)\] ", g) for g in goals)
