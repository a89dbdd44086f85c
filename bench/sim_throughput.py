"""Closed-loop simulation throughput: the CasADi reference and C in the loop.

Run: python bench/sim_throughput.py [--spec SPEC] [--repeat R]
For 1e4, 1e5 and 1e6 samples of experiment 1's loop (the paper's design and its linear
baseline on the simulated manipulator, the horizon stretched to K samples), prints
samples/s of the reference on CasADi's VM (``RFTC_REFERENCE=vm``: one call per 100-sample
chunk on numpy memory), of the reference compiled (CasADi's C of the same step,
``verification/reference/compiled.py``; the same values bit for bit) and of the generated C with
the CasADi-generated plant in one C loop. Timings are the median of R runs of the
simulation proper; building the CasADi functions (first VM call minus its evaluation: paid
once per structure, whatever the horizon), compiling the reference's step and compiling
the C are timed once, separately. Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import tempfile
import time
from fractions import Fraction
from pathlib import Path

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.verification.experiments import experiment_signals, paper_experiment, rig_plant
from rftc.verification.harness.build import build_library
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.reference.compiled import ENGINE_ENV, compiled_loop
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.loop import simulate

ROOT = Path(__file__).resolve().parents[1]

SIZES = (10_000, 100_000, 1_000_000)


def _median_rate(fn, samples: int, repeat: int) -> float:
    return samples / statistics.median(fn().seconds for _ in range(repeat))


def print_table(spec_path: str, sizes: tuple[int, ...] = SIZES, repeat: int = 3) -> list[tuple[str, int, float, float, float]]:
    """Print the throughput table; return (design, samples, VM/s, compiled reference/s, C loop/s) rows."""
    base = derive(load_spec(spec_path))
    rows = []
    print(f"{'design':<12}{'samples':>10}{'VM build s':>12}{'VM/s':>10}{'ref compile s':>15}{'reference/s':>13}{'C compile s':>13}{'C loop/s':>12}")
    with tempfile.TemporaryDirectory(prefix="rftc-bench-") as tmp:
        for design in (base, base.baseline()):
            c_dir = Path(tmp) / design.name
            write_tree(c_dir, generate_files(design))
            plant = rig_plant(design.spec)
            start = time.perf_counter()
            lib = build_library(c_dir, design.name, plant.model)
            compile_s = time.perf_counter() - start
            controller = ReferenceController.from_design(design)
            start = time.perf_counter()
            compiled_loop(plant.model, controller.structure)
            ref_compile_s = time.perf_counter() - start
            for samples in sizes:
                exp = dataclasses.replace(paper_experiment(design.spec, 1), duration=Fraction(samples) * design.spec.ts)
                signals = experiment_signals(design.spec, exp)
                os.environ[ENGINE_ENV] = "vm"
                start = time.perf_counter()
                first = simulate(controller, plant, signals)  # builds and caches the chunk function
                build_s = time.perf_counter() - start - first.seconds
                vm_rate = _median_rate(lambda controller=controller, plant=plant, signals=signals: simulate(controller, plant, signals), samples, repeat)
                del os.environ[ENGINE_ENV]
                ref_rate = _median_rate(lambda controller=controller, plant=plant, signals=signals: simulate(controller, plant, signals), samples, repeat)
                c_rate = _median_rate(lambda lib=lib, plant=plant, signals=signals: c_closed_loop(lib, plant, signals), samples, repeat)
                print(
                    f"{design.name:<12}{samples:>10}{build_s:>12.3f}{vm_rate:>10.3g}{ref_compile_s:>15.3f}{ref_rate:>13.3g}{compile_s:>13.3f}{c_rate:>12.3g}",
                    flush=True,
                )
                rows.append((design.name, samples, vm_rate, ref_rate, c_rate))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "examples" / "paper-manipulator.toml"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, {platform.machine()}, {platform.processor() or 'cpu ?'}")
    print_table(args.spec, SIZES, args.repeat)


if __name__ == "__main__":
    main()
