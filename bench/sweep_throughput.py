"""Sweep throughput: one worker's closed-loop samples/s and what a LocalCluster adds.

Run: python bench/sweep_throughput.py [--runs 1000] [--smoke]
Experiment 1 of the bundled spec (6 s, 60 000 samples a run) with a 2^14-count encoder,
the design and its baseline, realisations of the encoder's zero offset.

1. One worker in this process (no scheduler): the C-in-the-loop run and its metrics, for
   R runs of one compiled point (median samples/s over the runs, and the total).
2. ``rftc sweep`` end to end (cluster start, compiles, rows written) with 1 worker and
   with every core: RUNS runs each; wall seconds, samples/s, and the ratio.
Ends with the goals of issue 10 (one worker >= 2e6 samples/s; every core >= 1.6x one
worker; 1000 runs in under 60 s), each marked met or not met. Not a test: the numbers
depend on the machine and on what else it runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from rftc.cli import main as rftc_main
from rftc.sweeps.engine import default_workers
from rftc.sweeps.plan import build_point
from rftc.verification.studies.sweep_runs import Point, compile_point, run_batch

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "paper-manipulator.toml"
SENSOR = {"rig.sensor.kind": "encoder", "rig.sensor.bits": 14}


def one_worker(runs: int, duration: str | None) -> tuple[float, float, int]:
    """(median samples/s of a run, samples/s over all runs, samples a run) in this process."""
    base = tomllib.loads(SPEC.read_text())
    extra = {"rig.duration": duration} if duration else {}
    point = Point(build_point(0, base, {**SENSOR, **extra}).spec)
    shared = compile_point(point)
    run_batch(point, shared, [0], 0)  # load the library, warm the caches
    start = time.perf_counter()
    rows = run_batch(point, shared, list(range(runs)), 0)
    total = time.perf_counter() - start
    samples = int(rows[0]["samples"])  # type: ignore[call-overload]
    return statistics.median(samples / float(r["seconds"]) for r in rows), samples * runs / total, samples  # type: ignore[arg-type]


def sweep(workers: int, realisations: int, duration: str | None) -> tuple[float, float, int]:
    """(wall seconds, samples/s over the wall time, runs) of one ``rftc sweep``."""
    with tempfile.TemporaryDirectory(prefix="rftc-bench-sweep-") as tmp:
        args = ["sweep", str(SPEC), *(a for k, v in SENSOR.items() for a in ("--set", f"{k}={v}"))]
        args += ["--vary", "variant=design,baseline", "--realisations", str(realisations), "--workers", str(workers), "-o", tmp]
        if duration:
            args += ["--set", f"rig.duration={duration}"]
        start = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):  # the command's own closing line is not part of the table
            status = rftc_main(args)
        wall = time.perf_counter() - start
        if status != 0:
            raise SystemExit(f"rftc sweep exited {status}")
        summary = json.loads((Path(tmp) / "summary.json").read_text())
        samples = summary["this_invocation"]["samples"]
        return wall, samples / wall, summary["this_invocation"]["runs"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs of each rftc sweep (design + baseline, half each)")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes (CI): 8 runs of 0.25 s")
    args = parser.parse_args()
    runs, duration, local = (8, "2.25", 4) if args.smoke else (args.runs, None, 40)
    cores = default_workers()
    print(f"# machine : {platform.machine()} {platform.processor() or ''}, {cores} cores (load {os.getloadavg()[0]:.1f}), python {platform.python_version()}")
    print("## 1. one worker, this process")
    rate_median, rate_total, samples = one_worker(local, duration)
    print(f"{'runs':>6}  {'samples/run':>11}  {'median samples/s':>16}  {'total samples/s':>15}")
    print(f"{local:>6}  {samples:>11}  {rate_median:>16.3g}  {rate_total:>15.3g}")
    print("## 2. rftc sweep end to end (cluster start, compiles, rows written)")
    print(f"{'workers':>7}  {'runs':>6}  {'wall s':>7}  {'samples/s':>10}")
    results = {}
    for workers in sorted({1, cores}):
        sys.stderr.flush()
        wall, rate, done = sweep(workers, max(1, runs // 2), duration)
        results[workers] = (wall, rate)
        print(f"{workers:>7}  {done:>6}  {wall:>7.1f}  {rate:>10.3g}", flush=True)
    speedup = results[cores][1] / results[1][1]
    print(f"ratio every core / one worker: {speedup:.2f}")
    print("## goals")
    print(f"[{'met' if rate_total >= 2e6 else 'NOT met'}] one worker >= 2e6 closed-loop samples/s (measured {rate_total:.3g})")
    print(f"[{'met' if cores >= 2 and speedup >= 1.6 else 'NOT met'}] {cores} cores >= 1.6x one worker (measured {speedup:.2f})")
    if not args.smoke:
        print(
            f"[{'met' if results[cores][0] < 60 else 'NOT met'}] {runs} runs of experiment 1 in under 60 s on {cores} cores (measured {results[cores][0]:.1f} s)"
        )


if __name__ == "__main__":
    main()
