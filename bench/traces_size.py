"""traces.parquet of the main job: its size, the build's CPU time with and without it, and
how closely the report's numbers are recomputed from it.

Run: python bench/traces_size.py [SPEC] (default examples/paper-manipulator.toml)

Runs ``rftc build SPEC`` twice in child processes (with traces, and ``--no-traces``) and
prints the file's size, each build's CPU time (user + system, children included), the
load average, and per run of the file the band width recomputed from ``output − r`` over
the report's window against results.json's.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]


def build(spec: Path, out: Path, *extra: str) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([*RFTC, "build", str(spec), "-o", str(out), *extra], check=True, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    spec = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples" / "paper-manipulator.toml"
    with tempfile.TemporaryDirectory() as tmp:
        with_traces = build(spec, Path(tmp) / "a")
        without = build(spec, Path(tmp) / "b", "--no-traces")
        path = Path(tmp) / "a" / "traces.parquet"
        size = path.stat().st_size
        runs = pd.read_parquet(path)
        results = json.loads((Path(tmp) / "a" / "results.json").read_text())
        worst = 0.0
        for key, exp in results["experiments"].items():
            duration = float(exp.get("duration_s", runs.t.max()))
            lo = 2.0 if duration > 4 else duration / 2  # the report's window (docs/spec.md)
            for role, side in (("design", "design"), ("comparison", "baseline")):
                run = runs[(runs.experiment == key) & (runs.role == role)]
                steady = run[(run.t >= lo) & (run.t <= duration)]
                err = steady.output - steady.r
                metrics = exp.get(side, {})
                want = metrics.get("band_width", metrics.get("band_width_deg"))
                if "band_width_deg" in metrics:
                    err = err * 180 / 3.141592653589793
                if want and pd.notna(want) and abs(want) < 1e30:
                    worst = max(worst, abs(float(err.max() - err.min()) - want) / want)
    print(f"load average {os.getloadavg()[0]:.1f}")
    print(f"traces.parquet {size / 1e6:.1f} MB, {len(runs)} rows, columns {', '.join(f'{c}:{runs[c].dtype}' for c in runs.columns)}")
    print(f"build CPU {with_traces:.1f} s with traces, {without:.1f} s with --no-traces")
    print(f"band width recomputed from the file: worst relative difference {worst:.1e}")


if __name__ == "__main__":
    main()
