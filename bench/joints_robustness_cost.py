"""Benchmark: what the multi-joint build's Sensor robustness section costs (examples/two-link-arm.toml).

Run: python bench/joints_robustness_cost.py [--reps R] [--builds B] [--smoke]

1. CPU seconds per run (one experiment-1 run of the C loop on the arm, every joint through
   its own encoder) for each resolution 2^12…2^20, the design and the baseline: the median
   of R runs (process time, so the machine's load does not enter), and the one-off compile
   of the two loops (this process and the compiler, wall).
2. ``rftc build`` of the example with ``--sensor-realisations 0`` and with the default
   (``app/reporting/robustness.py`` JOINTS_BITS, ``app/reporting/robustness.py`` REALISATIONS), B builds each: wall and CPU
   (user + sys of the build and its workers and compilers), medians.
The load average is printed: on a shared machine the walls are pessimistic, the CPU not.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rftc.designer.joints import derive_joints, parse_any_text
from rftc.reporting.robustness import JOINTS_BITS as BITS
from rftc.reporting.robustness import REALISATIONS
from rftc.verification.experiments import rig_references, run_samples
from rftc.verification.studies.sweep_runs import ARM_VARIANTS as VARIANTS
from rftc.verification.studies.sweep_runs import arm_encoder_loop as robustness_loop
from rftc.verification.studies.sweep_runs import joint_offsets
from rftc.verification.studies.sweep_runs import run_arm_realisation as run_realisation

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two-link-arm.toml"


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def per_run(text: str, bits: list[int], reps: int) -> None:
    design = derive_joints(parse_any_text(text))
    start, cpu0 = time.perf_counter(), _children_cpu()
    loops = {v: robustness_loop(design, v) for v in VARIANTS}
    print(f"compile of the two loops: {time.perf_counter() - start:.2f} s wall, compilers {_children_cpu() - cpu0:.2f} s CPU")
    r = rig_references(design, run_samples(design))
    print(f"\n{run_samples(design)} samples a run, median of {reps} runs (realisations 0..{reps - 1})\n")
    print("| bits | design CPU s/run | baseline CPU s/run |")
    print("|---|---|---|")
    for b in bits:
        cells = []
        for v in VARIANTS:
            times = []
            for i in range(reps):
                t = time.process_time()
                run_realisation(loops[v], design, b, joint_offsets(0, i, design.J), r)
                times.append(time.process_time() - t)
            cells.append(f"{statistics.median(times):.3f}")
        print(f"| {b} | {' | '.join(cells)} |")


def build(extra: list[str]) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as out:
        cpu0, start = _children_cpu(), time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", "from rftc.cli import run; run()", "build", str(EXAMPLE), "-o", out, "--force", *extra], check=True, capture_output=True
        )
        return time.perf_counter() - start, _children_cpu() - cpu0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--builds", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="a 0.5 s run, one resolution, no builds (CI)")
    args = ap.parse_args()
    print(f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}; {os.cpu_count()} cores")
    text = EXAMPLE.read_text()
    if args.smoke:
        text = re.sub(r"^duration = 6 ", 'duration = "0.5" ', text, flags=re.M)
        per_run(text, [14], 1)
        return
    per_run(text, list(range(12, 21)), args.reps)
    print(f"\nrftc build, median of {args.builds} (default rows 2^{', 2^'.join(map(str, BITS))}, {REALISATIONS} realisations)\n")
    print("| build | wall s | CPU s |")
    print("|---|---|---|")
    for label, extra in (("--sensor-realisations 0", ["--sensor-realisations", "0"]), ("default", [])):
        runs = [build(extra) for _ in range(args.builds)]
        print(f"| {label} | {statistics.median(w for w, _ in runs):.2f} | {statistics.median(c for _, c in runs):.2f} |")
    print(f"\nload average {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
