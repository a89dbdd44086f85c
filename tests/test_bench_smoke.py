"""CI smoke test of bench/step_cost.py: tiny sizes, the tables' shape, never timings.

The script is run by path (not ``python -m``) so that it imports the installed package,
as a user running it would. Only the presence of the rows and that every number is
finite and positive is checked: no timing, no ratio, no goal outcome is asserted.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hang_guard import HANG_S

ROOT = Path(__file__).resolve().parents[1]
LABELS = ("paper FT (2,3)", "paper GPI (2,3)")
CASES = [(label + scheme, scalar) for scheme in ("", " implicit") for label in LABELS for scalar in ("double", "float")]

pytestmark = [
    pytest.mark.slow,  # the benchmarks' smoke runs: scripts, not the package; seconds each
    pytest.mark.skipif(
        shutil.which("valgrind") is None or shutil.which("gcc") is None,
        reason="the step benchmark needs gcc and valgrind (.ci/run installs valgrind as root)",
    ),
]


@pytest.fixture(scope="module")
def output() -> str:
    proc = subprocess.run([sys.executable, "bench/step_cost.py", "--smoke"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def _section(text: str, heading: str) -> list[list[str]]:
    """The rows of the table under the line starting with ``heading``, split into cells."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(heading))
    rows = []
    for line in lines[start + 1 :]:
        if not line.strip() or line.startswith("#"):
            if rows:
                break
            continue
        rows.append(re.split(r"\s{2,}", line.strip()))
    return rows


def _numbers(cells: list[str]) -> list[float]:
    values = [float(v) for c in cells for v in c.split("/")]  # "log/exp" cells hold two
    assert all(math.isfinite(v) for v in values), cells
    return values


def test_header_names_machine_and_compiler(output: str) -> None:
    assert re.search(r"^# machine : .+, \d+ cores", output, re.M)
    assert re.search(r"^# compiler: .*gcc", output, re.M)


@pytest.mark.parametrize("heading, pow_columns", [("## 1a.", 5), ("## 1b.", 0)])
def test_step_tables_have_every_case(output: str, heading: str, pow_columns: int) -> None:
    header, rule, *rows = _section(output, heading)
    assert header[:2] == ["design (n,m)", "scalar"] and set("".join(rule)) == {"-"}
    assert [(r[0], r[1]) for r in rows] == CASES
    for row in rows:
        assert len(row) == len(header)
        values = _numbers(row[2:])
        assert len(values) == len(header) - 2 + (heading == "## 1a.")
        # pow calls may be 0 (the linear baseline); instructions, ns, ratios, checksum
        # differences are positive or, for the checksum, at least 0
        assert all(v >= 0 for v in values[:pow_columns])
        assert all(v > 0 for v in values[pow_columns : len(values) - (heading == "## 1b.")])


def test_finite_time_rows_call_pow(output: str) -> None:
    for row in _section(output, "## 1a.")[2:]:
        if row[0].startswith("paper FT"):
            assert all(float(v) > 0 for v in row[2:5])
        if row[0] == "paper FT (2,3) implicit":  # its Newton start: one log and one exp
            assert row[5] == "1.00/1.00"


def test_design_time_rows(output: str) -> None:
    header, *rows = _section(output, "## 2.")
    assert header == ["N", "derive ms", "render ms", "total ms", "certified"]
    assert [r[0] for r in rows] == ["4", "5"]
    for row in rows:
        assert all(v > 0 for v in _numbers(row[1:4])) and row[4] == "True"


def test_simulation_throughput_rows(output: str) -> None:
    header, *rows = _section(output, "## 3.")
    assert header == ["design", "samples", "VM build s", "VM/s", "ref compile s", "reference/s", "C compile s", "C loop/s"]
    assert [(r[0], r[1]) for r in rows] == [("paper", "1000"), ("paper_gpic", "1000")]
    for row in rows:
        assert all(v > 0 for v in _numbers(row[2:]))


def test_goals_printed(output: str) -> None:
    goals = [g for g in output.split("## goals", 1)[1].strip().splitlines() if g.startswith("[")]
    assert len(goals) == 6 and all(re.match(r"\[(met|NOT met)\] ", g) for g in goals)
    assert "implicit step <= 1.6x the explicit step's instructions" in output
