"""Wall and CPU time of ``rftc build`` on the chain example, per step.

Run: python bench/chain_build.py [--spec examples/chain-n3m2.toml] [--runs 3] [--build-args "--sensor-realisations 0"]

Each run is a fresh process (``rftc build SPEC -o TMP --force``), so imports and CasADi's
function construction count as a user sees them. Printed per run: the wall time, the
CPU time of the process and its children (user + sys; the C compiler, the sensor
section's workers; on a shared machine the wall time includes waiting for a core, the CPU
time does not), and the step timings from results.json; then the
median and the spread over the runs, the 1-minute load average before the first run,
and the goal of issue 17 (build on a chain spec <= 8 s, median wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from report import goal, machine_lines, table

from rftc.designer.spec.model import load_spec

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 8.0


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def one_build(spec: Path, out: Path, extra: list[str]) -> tuple[float, float, dict[str, float]]:
    """(wall s, CPU s of it and its children, step timings) of one ``rftc build`` in a fresh process."""
    cpu, start = _cpu(), time.perf_counter()
    cmd = [sys.executable, "-c", "from rftc.cli import run; run()", "build", str(spec), "-o", str(out), "--force", *extra]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise SystemExit(f"rftc build failed ({proc.returncode}): {proc.stderr.strip()}")
    steps = json.loads((out / "results.json").read_text())["timings_s"]
    return wall, _cpu() - cpu, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "examples" / "chain-n3m2.toml"))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--build-args", default="", help='more arguments of rftc build, e.g. "--sensor-realisations 0"')
    args = parser.parse_args()
    print(machine_lines("cc", [])[0])
    load = os.getloadavg()[0]
    results = []
    with tempfile.TemporaryDirectory(prefix="rftc-bench-") as tmp:
        for i in range(args.runs):
            results.append(one_build(Path(args.spec), Path(tmp) / f"out{i}", args.build_args.split()))
    steps = list(results[0][2])
    rows = [[f"run {i + 1}", f"{w:.2f}", f"{c:.2f}", *(f"{s[k]:.2f}" for k in steps)] for i, (w, c, s) in enumerate(results)]
    walls, cpus = [r[0] for r in results], [r[1] for r in results]
    rows.append(
        ["median", f"{statistics.median(walls):.2f}", f"{statistics.median(cpus):.2f}", *(f"{statistics.median(r[2][k] for r in results):.2f}" for k in steps)]
    )
    short = [k.split(" ")[0] if len(k) > 12 else k for k in steps]
    table(
        f"rftc build {Path(args.spec).name} {args.build_args}: {args.runs} runs, load average {load:.2f} before the first",
        ["", "wall [s]", "CPU [s]", *short],
        rows,
    )
    print("# steps: " + "; ".join(f"{s} = {k}" for s, k in zip(short, steps)))
    print(f"# spread of the wall time: {min(walls):.2f} .. {max(walls):.2f} s")
    median = statistics.median(walls)
    if load_spec(args.spec).rig.kind != "chain":
        return  # the goal is for a chain spec
    print(goal(f"rftc build on a chain spec <= {GOAL_S:g} s", median <= GOAL_S, f"median wall {median:.2f} s, CPU {statistics.median(cpus):.2f} s"))


if __name__ == "__main__":
    main()
