"""Benchmark: what a run-time bandwidth costs in the C (codegen.tunable), and how its gains round.

Run: python bench/tunable_cost.py [--smoke]

1. Instructions per ``NAME_set_<parameter>`` call and per ``NAME_step`` with the gains in
   the state, against the same step with the gains compiled in: callgrind with
   ``--toggle-collect=<function>`` (inclusive), runs of K1 and K2 calls subtracted and
   divided by K2 − K1 (bench/runner.py's method). The set calls alternate between two
   values inside the certified set, so every call recomputes and stores the gains.
2. Rounding: for R log-uniform values per tunable parameter of the row (seed 16), each gain as ``NAME_set_…`` computes it against the exact gain rounded
   once (what a regeneration at that value prints): the share that is bit-identical and
   the worst difference in ulp, beside the bound K + 1/2 (rftc.designer.targets.c99.tune).

Everything compiled goes to a temporary folder that is removed at the end.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import tempfile
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import report
import runner

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from rftc.designer.codegen import generate_files  # noqa: E402
from rftc.designer.design import Design, derive  # noqa: E402
from rftc.designer.spec.at import at_values  # noqa: E402
from rftc.designer.spec.model import parse_spec  # noqa: E402
from rftc.designer.targets.c99.printer import C99Printer  # noqa: E402
from rftc.designer.targets.c99.target import STRICT_CFLAGS  # noqa: E402
from rftc.designer.targets.c99.tune import sections  # noqa: E402
from rftc.designer.tunable import c_name, value_in_c  # noqa: E402
from rftc.verification.harness.build import build_library  # noqa: E402
from rftc.verification.harness.files import write_tree  # noqa: E402

EXAMPLES = ROOT / "examples"
CC = os.environ.get("CC", "gcc")

_DRIVER = r"""#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "@P@.h"
int main(int argc, char **argv)
{
    @P@_state s;
    @P@_real r[@U@_N + 1] = {0};
    volatile double sink = 0;
    long k, K = argc > 2 ? atol(argv[2]) : 0;
    int bad = 0;
    @P@_init(&s, 0);
    if (strcmp(argv[1], "set") == 0) {
        for (k = 0; k < K; ++k) bad |= @SET@(&s, (k & 1) ? (@P@_real)@V1@ : (@P@_real)@V2@);
    } else {
        for (k = 0; k < K; ++k) sink += (double)@P@_step(&s, (@P@_real)(1e-3 * (double)(k % 97)), r);
    }
    printf("%d %g\n", bad, sink);
    return bad;
}
"""


def _doc(example: str, tunable: list[str], scalar: str) -> dict:
    doc = tomllib.loads((EXAMPLES / example).read_text())
    doc["codegen"] = {**doc.get("codegen", {}), "scalar": scalar, "tunable": tunable}
    return doc


def _order_doc(n: int, m: int, tunable: list[str], scalar: str) -> dict:
    big_n = n + m
    return {
        "name": f"o{n}{m}",
        "plant": {"order": n, "input_gain": 1},
        "disturbance": {"order": m},
        "controller": {"rho": "9/10", "poles": {"bandwidth": 10}},
        "observer": {"iota": f"-2/{2 * big_n + 1}", "poles": {"bandwidth": 40}},
        "sampling": {"period": "1e-4"},
        "codegen": {"scalar": scalar, "tunable": tunable},
    }


def cases(scalar: str) -> list[tuple[str, dict, str]]:
    """(label, spec document, the parameter whose set function is measured)."""
    paper_all = ["observer.bandwidth", "observer.damping", "observer.kappa", "controller.bandwidth", "controller.damping"]
    return [
        ("paper, observer.bandwidth", _doc("paper-manipulator.toml", ["observer.bandwidth"], scalar), "observer.bandwidth"),
        ("paper, controller.bandwidth", _doc("paper-manipulator.toml", ["controller.bandwidth"], scalar), "controller.bandwidth"),
        ("paper, all five; obs. bandwidth", _doc("paper-manipulator.toml", paper_all, scalar), "observer.bandwidth"),
        ("chain (3,2), observer.bandwidth", _doc("chain-n3m2.toml", ["observer.bandwidth"], scalar), "observer.bandwidth"),
        ("N = 12 (4,8), observer.bandwidth", _order_doc(4, 8, ["observer.bandwidth"], scalar), "observer.bandwidth"),
    ]


def _build(design: Design, folder: Path, setter: str, v1: float, v2: float) -> Path:
    """The controller and the driver; ``setter`` "" for a build without codegen.tunable."""
    write_tree(folder, generate_files(design))
    text = _DRIVER.replace("@SET@(&s, (k & 1) ? (@P@_real)@V1@ : (@P@_real)@V2@)", "0") if not setter else _DRIVER
    text = text.replace("@SET@", setter).replace("@V1@", repr(v1)).replace("@V2@", repr(v2))
    (folder / "driver.c").write_text(text.replace("@P@", design.name).replace("@U@", design.name.upper()))
    exe = folder / "driver"
    subprocess.run([CC, *STRICT_CFLAGS, f"{design.name}.c", "driver.c", "-o", str(exe), "-lm"], cwd=folder, check=True)
    return exe


def _per_call(exe: Path, symbol: str, mode: str, k1: int, k2: int) -> float:
    counts = []
    for k in (k1, k2):
        out = exe.parent / f"cg.{mode}.{k}.out"
        subprocess.run(
            ["valgrind", "--tool=callgrind", f"--toggle-collect={symbol}", f"--callgrind-out-file={out}", str(exe), mode, str(k)],
            check=True,
            capture_output=True,
        )
        counts.append(runner._parse(out.read_text(), str(exe)).instructions)
    return (counts[1] - counts[0]) / (k2 - k1)


def cost_rows(root: Path, k1: int, k2: int) -> list[list[str]]:
    rows = []
    for scalar in ("double", "float"):
        for i, (label, doc, parameter) in enumerate(cases(scalar)):
            design = derive(parse_spec(doc))
            section, key = parameter.split(".")
            value = float(getattr(getattr(design.spec, section).poles, key))
            setter = f"{design.name}_set_{c_name(parameter)}"
            exe = _build(design, root / f"{scalar}{i}", setter, value * 1.1, value * 0.9)
            set_ir = _per_call(exe, setter, "set", k1, k2)
            step_ir = _per_call(exe, f"{design.name}_step", "step", k1, k2)
            plain = derive(parse_spec({**doc, "codegen": {"scalar": scalar}}))
            exe_plain = _build(plain, root / f"{scalar}{i}-plain", "", 0, 0)
            step_plain = _per_call(exe_plain, f"{plain.name}_step", "step", k1, k2)
            rows.append([label, scalar, str(design.N if section == "observer" else design.n), report.fmt(set_ir), report.fmt(step_ir), report.fmt(step_plain)])
    return rows


def rounding_rows(root: Path, realisations: int) -> list[list[str]]:
    rows = []
    for scalar in ("double", "float"):
        for i, (label, doc, _) in enumerate(cases(scalar)):
            tunable = list(doc["codegen"]["tunable"])
            design = derive(parse_spec(doc))
            lib = build_library(_written(design, root / f"r{scalar}{i}"), design.name)
            secs = sections(design, C99Printer(design).literal)
            bounds = [(f"{g.symbol}", g.roundings) for sec in sorted(secs, key=lambda s: s.which != "observer") for g in sec.gains]
            rng = random.Random(16)
            same = [0] * len(bounds)
            worst = [0.0] * len(bounds)
            refused = 0
            for _ in range(realisations):
                values = {p: 10.0 ** rng.uniform(-2, 6 if p.endswith("bandwidth") else 2) for p in tunable}
                state = lib.init(0.0)
                if any(lib.set(state, p, v) for p, v in values.items()):
                    refused += 1  # a gain overflows the type (ω^N): outside what it can hold
                    continue
                exact_design = derive(at_values(design.spec, {p: value_in_c(Fraction(v), scalar) for p, v in values.items()}))
                order = [sec.which for sec in sorted(secs, key=lambda s: s.which != "observer")]
                exact = [g for w in order for g in (exact_design.ell if w == "observer" else exact_design.c)]
                got = [g for w in order for g in (state.ell if w == "observer" else state.c)]
                for j, (c, g) in enumerate(zip(got, exact, strict=True)):
                    if scalar == "float":
                        r = np.float32(float(g))
                        ulps = abs(float(np.float32(c)) - float(r)) / float(np.spacing(r))
                    else:
                        ulps = abs(c - float(g)) / math.ulp(float(g))
                    same[j] += ulps == 0
                    worst[j] = max(worst[j], ulps)
            taken = realisations - refused
            design_label = label.replace("; obs. bandwidth", "")
            for j, (sym, k) in enumerate(bounds):
                rows.append([design_label, scalar, str(taken), sym, str(k), f"{100 * same[j] / max(taken, 1):.0f}%", f"{worst[j]:.3g}", f"{k + 0.5:g}"])
    return rows


def _written(design: Design, folder: Path) -> Path:
    write_tree(folder, generate_files(design))
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes (CI)")
    args = parser.parse_args()
    k1, k2, realisations = (16, 48, 20) if args.smoke else (1000, 3000, 300)
    print(f"# load average {os.getloadavg()[0]:.2f} (instruction counts do not depend on it)")
    print(f"# compiler {report._first_line([CC, '--version'])}; flags {' '.join(STRICT_CFLAGS)}")
    with tempfile.TemporaryDirectory(prefix="rftc-bench-tune-") as tmp:
        root = Path(tmp)
        report.table(
            f"1. instructions per call (callgrind inclusive, (Ir(K2) - Ir(K1))/(K2 - K1), K1 = {k1}, K2 = {k2})",
            ["design, parameter set", "scalar", "gains", "Ir set", "Ir step (tunable)", "Ir step (fixed gains)"],
            cost_rows(root, k1, k2),
        )
        report.table(
            f"2. set gains against the exact gain rounded once: bit-identical share / worst ulp, {realisations} values per row (seed 16; values whose gains overflow the type are refused by the C and left out)",
            ["design, tunable", "scalar", "values", "gain", "K", "bit-identical", "worst ulp", "bound ulp"],
            rounding_rows(root, realisations),
        )


if __name__ == "__main__":
    main()
