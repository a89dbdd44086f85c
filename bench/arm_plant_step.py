"""Cost of one sample of the arm plant's step in C (CasADi's codegen, as C in the loop runs it).

Run: python bench/arm_plant_step.py [--spec SPEC] [--samples K] [--repeat R] [--substeps 1,2,4] [--smoke]
For each number of RK4 substeps per sample, generates ``rftc_plant`` (the rig's true arm)
with ``verification/harness/driver.write_plant_c``, compiles it with a timing loop at -O2 and
prints, per sample: the CasADi instruction count and transcendental calls of the step,
machine instructions counted by valgrind's callgrind (when installed), the median CPU
time over R runs of K samples (``clock()``: other processes' load counts less than in
wall time), and the step's accuracy: the largest angle error over 2000 samples against
scipy's DOP853 on the same rhs. The plant alone: C in the loop adds the controller's step.
Not a test: numbers depend on the machine; the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import tempfile
import tomllib
from pathlib import Path

import casadi as ca

from rftc.designer.numbers import parse_number
from rftc.designer.rigs.arm import ArmRig
from rftc.designer.rigs.registry import parse_rig
from rftc.designer.table import Table
from rftc.verification.experiments import SUBSTEPS
from rftc.verification.harness.driver import write_plant_c
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.model import plant_functions

ROOT = Path(__file__).resolve().parents[1]
_TRANSCENDENTAL = (ca.OP_SIN, ca.OP_COS, ca.OP_TANH, ca.OP_EXP, ca.OP_LOG, ca.OP_POW)

_MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "rftc_plant.h"
int main(int argc, char **argv) {
    long samples = atol(argv[1]), k;
    casadi_int na, nr, niw, nw;
    const casadi_real **arg; casadi_real **res, *w; casadi_int *iw;
    double x[@NX@] = {0}, xn[@NX@], u[@NU@] = {0}, load[@NU@] = {0}, t, p[@NP@] = {@P@};
    clock_t start;
    int j;
    rftc_plant_work(&na, &nr, &niw, &nw);
    arg = malloc(sizeof(*arg) * (size_t)(na + 1)); res = malloc(sizeof(*res) * (size_t)(nr + 1));
    iw = malloc(sizeof(*iw) * (size_t)(niw + 1)); w = malloc(sizeof(*w) * (size_t)(nw + 1));
    start = clock();
    for (k = 0; k < samples; ++k) {
        t = k * p[0];
        for (j = 0; j < @NU@; ++j) u[j] = 0.05 * (j + 1) * (k % 200 < 100 ? 1.0 : -1.0);
        arg[0] = x; arg[1] = u; arg[2] = &t; arg[3] = load; arg[4] = p; res[0] = xn;
        rftc_plant(arg, res, iw, w, 0);
        for (j = 0; j < @NX@; ++j) x[j] = xn[j];
    }
    printf("%.9g %.17g\n", (double)(clock() - start) / CLOCKS_PER_SEC, x[0]);
    return 0;
}
"""


def _counts(f: ca.Function) -> tuple[int, int]:
    ops = [f.instruction_id(k) for k in range(f.n_instructions())]
    return len(ops), sum(op in _TRANSCENDENTAL for op in ops)


def _accuracy(plant, samples: int = 2000) -> float:
    """Max |q error| [rad] over ``samples`` samples from rest under a square-wave torque,
    against scipy's DOP853 at rtol 1e-12 on the plant's own rhs (u held per sample)."""
    import numpy as np
    from scipy.integrate import solve_ivp

    from rftc.verification.plants.model import rhs_function

    model, p = plant.model, np.asarray(plant.params)
    step, rhs, ts = plant_functions(model)[0], rhs_function(model), plant.params[0]
    x, y, worst = np.array(plant.x0), np.array(plant.x0), 0.0
    for k in range(samples):
        u = np.array([0.05 * (j + 1) * (1.0 if k % 200 < 100 else -1.0) for j in range(model.channels)])
        x = np.asarray(step(x, u, k * ts, np.zeros(model.channels), p)).ravel()
        sol = solve_ivp(
            lambda t, z, u=u: np.asarray(rhs(z, u, t, np.zeros(model.channels), p)).ravel(), (k * ts, (k + 1) * ts), y, rtol=1e-12, atol=1e-14, method="DOP853"
        )
        y = sol.y[:, -1]
        worst = max(worst, float(np.abs((x - y)[list(model.output_states)]).max()))
    return worst


def _arm(spec_path: Path) -> tuple[ArmRig, float]:
    """The spec's ``[rig]`` (kind arm) and sampling period, read alone: whatever form its controller tables take."""
    doc = tomllib.loads(spec_path.read_text())
    rig = parse_rig(Table(doc["rig"], "rig"), 2, 3)
    if not isinstance(rig, ArmRig):
        raise SystemExit(f"{spec_path}: [rig] kind must be arm")
    return rig, float(parse_number(doc["sampling"]["period"], "sampling.period"))


def _row(spec_path: Path, substeps: int, samples: int, repeat: int, accuracy_samples: int) -> str:
    rig, ts = _arm(spec_path)
    plant = arm_plant(rig, ts, substeps)
    model = plant.model
    n_instr, n_trans = _counts(plant_functions(model)[0])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_plant_c(model, out)
        main_c = _MAIN.replace("@NX@", str(model.nx)).replace("@NU@", str(model.channels))
        main_c = main_c.replace("@NP@", str(len(plant.params))).replace("@P@", ", ".join(repr(v) for v in plant.params))
        (out / "main.c").write_text(main_c)
        exe = out / "bench"
        subprocess.run(["cc", "-O2", "-std=c99", "-o", str(exe), str(out / "main.c"), str(out / "rftc_plant.c"), "-lm"], check=True)
        runs = [subprocess.run([str(exe), str(samples)], check=True, capture_output=True, text=True) for _ in range(repeat)]
        cpu = sorted(float(r.stdout.split()[0]) for r in runs)[repeat // 2]
        instructions = "no valgrind"
        if shutil.which("valgrind"):
            small = 10_000
            log = subprocess.run(
                ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out / 'cg.out'}", "--toggle-collect=rftc_plant", str(exe), str(small)],
                capture_output=True,
                text=True,
            ).stderr
            found = re.search(r"Collected : (\d+)", log)
            instructions = f"{int(found.group(1)) / small:.0f}" if found else "not found"
    ns = cpu / samples * 1e9
    return f"| {substeps} | {n_instr} | {n_trans} | {instructions} | {ns:.0f} ({samples / cpu:.3g}/s) | {_accuracy(plant, accuracy_samples):.1e} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "examples" / "two-link-arm.toml"))
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--substeps", default=f"1,2,{SUBSTEPS}", help="comma-separated RK4 substeps per sample")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes for CI: the table's shape, not its numbers")
    args = ap.parse_args()
    accuracy_samples = 2000
    if args.smoke:
        args.samples, args.repeat, accuracy_samples = 1000, 1, 20
    spec_path = Path(args.spec)
    print(f"arm plant step in C, {_arm(spec_path)[0].channels} joints ({spec_path.name}); the loops' default is {SUBSTEPS} substeps")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; CPU time is the median of {args.repeat} runs of {args.samples} samples")
    print(
        "| RK4 substeps | CasADi instructions | sin/cos/tanh | machine instructions (callgrind) | CPU ns per sample | max q error vs DOP853, 2000 samples [rad] |"
    )
    print("|---|---|---|---|---|---|")
    for substeps in (int(v) for v in args.substeps.split(",")):
        print(_row(spec_path, substeps, args.samples, args.repeat, accuracy_samples), flush=True)


if __name__ == "__main__":
    main()
