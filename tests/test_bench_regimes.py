"""bench/regimes.py (issue 24, item 5): every regime is a valid rig, and the smoke run's table.

The regimes are checked by building each one's spec as the bench does (a misspelt key or a
value the spec refuses fails here, not half an hour into a run); the sampling regime must
really be ten times slower with the implicit step, and the model-error regimes must set the
true inertia. The smoke run (one regime, a 2.5 s run, budget 4) checks the table's shape and
that its numbers are finite; no number, ratio or timing is asserted.
"""

from __future__ import annotations

import importlib.util
import math
import re
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hang_guard import HANG_S

from rftc.commands.sweep import read_spec_data
from rftc.sweeps.plan import build_point

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "regimes.py"


def _bench() -> object:
    spec = importlib.util.spec_from_file_location("bench_regimes", SCRIPT)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_regimes"] = module
    spec.loader.exec_module(module)
    return module


def test_every_regime_builds_the_rig_it_names() -> None:
    bench = _bench()
    _text, base = read_spec_data(str(bench.SPEC))  # type: ignore[attr-defined]
    seen = {}
    for key, regime in bench.REGIMES.items():  # type: ignore[attr-defined]
        sensor = {"kind": "ideal"} if regime.bits is None else {"kind": "encoder", "bits": regime.bits}
        spec = build_point(0, base, {"rig.sensor": sensor, **dict(regime.fixed)}).spec
        seen[key] = spec
    assert seen["slow"].ts == Fraction(1, 1000) and seen["slow"].codegen.scheme == "implicit"
    assert seen["18"].ts == Fraction(1, 10_000) and seen["18"].codegen.scheme == "euler"  # the spec's own
    assert seen["m0.5"].rig.inertia_ratio == Fraction(1, 2) and seen["m2"].rig.inertia_ratio == 2
    assert seen["20"].rig.inertia_ratio == Fraction(4, 5)  # the spec's own model error elsewhere
    assert bench.REGIMES["load"].experiment == 2 and all(r.experiment == 1 for k, r in bench.REGIMES.items() if k != "load")  # type: ignore[attr-defined]


@pytest.mark.slow  # a real tune of both families: tens of seconds
def test_smoke_prints_one_finite_row() -> None:
    proc = subprocess.run([sys.executable, str(SCRIPT), "--smoke", "--workers", "1"], cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("## where finite time wins"))
    assert lines[start + 1].startswith("regime")
    rows = [line for line in lines[start + 2 :] if line.strip()]
    assert len(rows) == 1 and rows[0].startswith("M/M0 = 2, 2^16")
    cells = re.split(r"\s{2,}", rows[0].strip())
    ft_peak, ft_rough, lin_peak, lin_rough = (float(c.split()[0]) for c in cells[1:5])
    assert all(math.isfinite(v) and v > 0 for v in (ft_peak, ft_rough, lin_peak, lin_rough)), cells
    assert re.fullmatch(r"= linear \(1\)|[\d.e+-]+ (\[[\d.e+-]+, [\d.e+-]+\]|\(no spread\))|\S+ \(other infeasible\)", cells[5]), cells
