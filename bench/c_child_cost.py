"""What running the C under test in a child process costs (verification/harness/child.py).

Run: python bench/c_child_cost.py [--spec SPEC] [--repeat R]
For each call ``rftc verify`` makes into the C (the load, the two replays, the closed
loop, the C API checks) of the design and of its baseline on experiment 1, prints the
CPU seconds (this process and its reaped children, user + system) and the wall time of
the call made in this process and in a forked child, the median of R repeats, and the
sum over one verify of both designs. Not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.verification.checks.verify import api_checks
from rftc.verification.experiments import experiment_signals, ideal_sensor, paper_experiment, rig_plant, run_experiment
from rftc.verification.harness.build import CLibrary, build_library, compile_library
from rftc.verification.harness.child import default_time_limit, isolated_library
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.loop import c_closed_loop, replay, replay_sync

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _median_cost(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = _cpu(), time.perf_counter()
        fn()
        cpu.append(_cpu() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall)


def print_table(spec_path: str, repeat: int = 7) -> list[tuple[str, str, float, float, float, float]]:
    """Print the table; return (design, call, CPU here, CPU child, wall here, wall child) rows."""
    import dataclasses

    base = derive(load_spec(spec_path))
    rows = []
    print(f"load average {os.getloadavg()[0]:.2f}; median of {repeat}")
    print(f"{'design':<12}{'call':<14}{'CPU here s':>11}{'CPU child s':>12}{'wall here s':>12}{'wall child s':>13}")
    with tempfile.TemporaryDirectory(prefix="rftc-bench-") as tmp:
        for design in (base, base.baseline()):
            c_dir = Path(tmp) / design.name
            write_tree(c_dir, generate_files(design))
            ideal = ideal_sensor(design.spec)
            exp = paper_experiment(design.spec, 1)
            ref = run_experiment(dataclasses.replace(design, spec=ideal), exp)
            plant = rig_plant(ideal)
            signals = experiment_signals(design.spec, exp)
            here = build_library(c_dir, design.name, plant.model)
            so = compile_library(c_dir, design.name, Path(tmp), plant.model)
            calls: dict[str, Callable[[CLibrary], object]] = {
                "replay": lambda c, ref=ref: (replay_sync(c, ref.y, ref.r, ref.xhat, ref.u), replay(c, ref.y, ref.r)),
                "closed loop": lambda c, plant=plant, signals=signals: c_closed_loop(c, plant, signals),
                "C API": lambda c, ref=ref, name=design.name: api_checks(name, c, ref),
            }
            with isolated_library(c_dir, design.name, plant.model, False, default_time_limit(ref.y.size)) as child:
                cost_here = _median_cost(lambda so=so, name=design.name, model=plant.model: CLibrary(so, name, model), repeat)
                cost_child = _median_cost(lambda: child.call("load", lambda c: c.n), repeat)
                rows.append((design.name, "load", cost_here[0], cost_child[0], cost_here[1], cost_child[1]))
                for label, fn in calls.items():
                    cost_here = _median_cost(lambda fn=fn, here=here: fn(here), repeat)
                    cost_child = _median_cost(lambda fn=fn, label=label: child.call(label, fn), repeat)
                    rows.append((design.name, label, cost_here[0], cost_child[0], cost_here[1], cost_child[1]))
    for row in rows:
        print(f"{row[0]:<12}{row[1]:<14}{row[2]:>11.4f}{row[3]:>12.4f}{row[4]:>12.4f}{row[5]:>13.4f}")
    sums = [sum(r[i] for r in rows) for i in range(2, 6)]
    print(f"{'one verify':<26}{sums[0]:>11.4f}{sums[1]:>12.4f}{sums[2]:>12.4f}{sums[3]:>13.4f}")
    print(f"children add {sums[1] - sums[0]:.4f} s CPU and {sums[3] - sums[2]:.4f} s wall per verify of both designs")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "examples" / "paper-manipulator.toml"))
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    print_table(args.spec, args.repeat)


if __name__ == "__main__":
    main()
