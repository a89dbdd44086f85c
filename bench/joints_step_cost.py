"""Benchmark: the multi-joint controller's step for J = 2 (examples/two-link-arm.toml).

Run: python bench/joints_step_cost.py [--samples K] [--reps R]

For the design (M0 = the arm model), its decentralised twin (M0 = the nominal M(0)'s
diagonal) and the linear baseline:
- instructions per ``arm_step``: callgrind with ``--toggle-collect=arm_step`` (inclusive:
  libm counts), runs of K1 and K2 steps subtracted and divided by K2 − K1;
- ns per step: the median of R timed ``arm_run`` calls over K recorded samples
  (clock_gettime in the driver), i.e. the controller alone in a C loop;
- samples/s of C in the loop: the generated step and the arm plant's CasADi-generated
  RK4 step (4, 2 and 1 substeps) in one C loop
  (``verification/harness/joints_cloop.py``), median of R runs.
Timings depend on the machine and its load (the load average is printed); instruction
counts do not.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.joints import Inertia, derive_joints, load_any_spec
from rftc.verification.harness.joints_cloop import JointsCLoop
from rftc.verification.harness.joints_loop import sinusoids
from rftc.verification.plants.arm import arm_plant

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two-link-arm.toml"
GOAL_C_LOOP = 1e6  # samples/s, issue 12

_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "arm.h"

static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }

int main(int argc, char **argv)
{
    const char *mode = argv[1];
    long K = atol(argv[2]), k;
    int reps = argc > 3 ? atoi(argv[3]) : 1, i;
    FILE *f = fopen("signals.bin", "rb");
    arm_real *y = malloc(sizeof(arm_real) * (size_t)K * ARM_J);
    arm_real *r = malloc(sizeof(arm_real) * (size_t)K * ARM_J * (ARM_N + 1));
    arm_real *u = malloc(sizeof(arm_real) * (size_t)K * ARM_J);
    arm_state s;
    double sum = 0;
    if (!f || fread(y, sizeof(arm_real), (size_t)K * ARM_J, f) != (size_t)K * ARM_J) return 2;
    if (fread(r, sizeof(arm_real), (size_t)K * ARM_J * (ARM_N + 1), f) != (size_t)K * ARM_J * (ARM_N + 1)) return 2;
    fclose(f);
    if (strcmp(mode, "count") == 0) {
        arm_init(&s, y);
        for (k = 0; k < K; ++k) arm_step(&s, y + k * ARM_J, r + k * ARM_J * (ARM_N + 1), u + k * ARM_J);
        printf("%g\n", (double)u[(K - 1) * ARM_J]);
        return 0;
    }
    for (i = 0; i < reps; ++i) {
        double t0;
        arm_init(&s, y);
        t0 = now();
        arm_run(&s, K, y, r, u);
        printf("ns %.3f\n", (now() - t0) / (double)K);
        for (k = 0; k < K * ARM_J; ++k) sum += u[k];
    }
    printf("checksum %.17g\n", sum);
    return 0;
}
"""


def _instructions(exe: Path, name: str, steps: int) -> int:
    out = exe.parent / f"cg.{steps}.out"
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--toggle-collect={name}_step", f"--callgrind-out-file={out}", str(exe), "count", str(steps)],
        check=True,
        capture_output=True,
        cwd=exe.parent,
    )
    for line in out.read_text().splitlines():
        if line.startswith("totals:") or line.startswith("summary:"):
            return int(line.split()[1])
    raise RuntimeError("callgrind output without totals")


def _variants():
    spec = load_any_spec(EXAMPLE)
    model = derive_joints(spec)
    m = [[Fraction("0.0795"), Fraction(0)], [Fraction(0), Fraction("0.0135")]]  # the nominal M(0)'s diagonal
    diag = derive_joints(spec.with_inertia(Inertia("diagonal", tuple(tuple(row) for row in m))))
    return [("M0(q) model", model), ("decentralised", diag), ("linear, M0(q)", model.baseline())]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=60_000)
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="rftc-jbench-") as tmp:
        for label, d in _variants():
            folder = Path(tmp) / label.replace(" ", "_").replace(",", "").replace("(", "").replace(")", "")
            folder.mkdir()
            files = generate_files(d)
            for fname in (f"{d.name}.h", f"{d.name}.c"):
                (folder / fname).write_text(files[fname])
            (folder / "driver.c").write_text(_DRIVER.replace("arm", d.name).replace("ARM_", f"{d.name.upper()}_"))
            rig, ts = d.spec.rig, float(d.spec.ts)
            r = sinusoids(
                [float(j.reference.amplitude) * np.pi / 180 for j in rig.joints], [float(j.reference.frequency) for j in rig.joints], 2, ts, args.samples
            )
            plant = arm_plant(rig, ts, 4)
            loop = JointsCLoop(files, d, plant, folder / "loop")
            run = loop.run(r, ts)  # the recorded y of the timed controller loop
            with open(folder / "signals.bin", "wb") as f:
                f.write(np.ascontiguousarray(run.q).tobytes())
                f.write(np.ascontiguousarray(r).tobytes())
            exe = folder / "driver"
            subprocess.run(["gcc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", "driver.c", f"{d.name}.c", "-o", "driver", "-lm"], check=True, cwd=folder)
            k1, k2 = 2_000, 12_000
            instructions = (_instructions(exe, d.name, k2) - _instructions(exe, d.name, k1)) / (k2 - k1)
            out = subprocess.run([str(exe), "time", str(args.samples), str(args.reps)], check=True, capture_output=True, text=True, cwd=folder).stdout
            ns = statistics.median(float(line.split()[1]) for line in out.splitlines() if line.startswith("ns"))
            rates = {}
            for sub in (4, 2, 1):
                lp = JointsCLoop(files, d, arm_plant(rig, ts, sub), folder / f"loop{sub}")
                rates[sub] = statistics.median(args.samples / lp.run(r, ts).seconds for _ in range(max(3, args.reps // 2)))
            rows.append((label, instructions, ns, 1e9 / ns, rates[4], rates[2], rates[1]))
    load = os.getloadavg()
    print(f"J = 2, {args.samples} samples, median of {args.reps}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (2 cores)")
    print(f"{'controller':<16}{'instr/step':>12}{'ns/step':>10}{'steps/s':>12}{'loop/s (4 sub)':>16}{'loop/s (2 sub)':>16}{'loop/s (1 sub)':>16}")
    for label, ins, ns, sps, r4, r2, r1 in rows:
        print(f"{label:<16}{ins:>12.0f}{ns:>10.1f}{sps:>12.3g}{r4:>16.3g}{r2:>16.3g}{r1:>16.3g}")
    print(f"goal: C in the loop >= {GOAL_C_LOOP:.0e} samples/s")


if __name__ == "__main__":
    main()
