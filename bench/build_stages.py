"""Where ``rftc build`` spends its time: the stage table of issue 15, for the code as it is.

Run: python bench/build_stages.py [--spec SPEC] [--repeat R] [--workers W]

``total`` is the wall time of the whole ``rftc build SPEC -o TMP`` command in a fresh
process (median of R). The stages are timed in this process, one after the other, each on
its own pool of W workers (default: rftc's default), with the same functions the build
calls: in the build itself the experiment, bisection and linear tasks share one pool map,
so the stages overlap there and their sum exceeds the total. ``imports`` is a fresh
process importing every module the build loads in its main process (python-control loads
only in the linear task's worker); ``linear`` is timed in a fresh process too, so that it
includes that import, as in the build. The "issue" column is issue 15's profile of the code
before this work (quiet machine, median of 3). CPU is this process's and its workers'
user + system time. Not a test: numbers depend on the machine and on what else runs;
the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: issue 15's table (s): the stage, and the name of the row in this script
ISSUE_TABLE: dict[str, float | None] = {
    "imports": 1.32,
    "verify": 1.08,
    "experiments": 3.82,
    "bisection": 5.69,
    "linear": 7.59,
    "finite-time study": None,  # added to the build after the issue's profile
    "robustness": None,  # added to the build after the issue's profile
    "figures + documents": 3.52,
    "total": 23.6,
    "total, --sensor-realisations 0": 23.6,
}
LABELS = {
    "imports": "imports (python-control moved to the linear task)",
    "verify": "verify: 2 reference runs, C builds, C runs",
    "experiments": "experiments 1 / 1 + encoder / 2 / 3 (14 runs + ξ)",
    "bisection": "bisection of the stable f-interval (2 × 19 probes)",
    "linear": "python-control prediction + margins at f = 1 (fresh process)",
    "finite-time study": "finite-time claim: FTSO and GPIO at Ts and Ts/2 (one task)",
    "robustness": "sensor robustness: 144 C-in-the-loop runs, 2 compiles",
    "figures + documents": "6 figures (on the pool) + HTML/Markdown",
    "total": "total: rftc build (fresh process)",
    "total, --sensor-realisations 0": "total without the sensor-robustness section",
}
IMPORTS = (
    "import rftc.cli, rftc.commands.build, rftc.reporting.sections, rftc.reporting.results, rftc.reporting.symbolic, rftc.reporting.robustness, "
    "rftc.verification.studies.suite, rftc.verification.checks.verify"
)


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _timed(fn: Callable[[], object]) -> tuple[float, float, object]:
    cpu, start = _cpu(), time.perf_counter()
    out = fn()
    return time.perf_counter() - start, _cpu() - cpu, out


def _fresh(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


LINEAR = (
    "import time; from rftc.pipeline import certified_design; from rftc.verification.studies.suite import linear_prediction; "
    "b = certified_design({spec!r}).baseline(); t = time.perf_counter(); linear_prediction(b); print(time.perf_counter() - t)"
)


def measure(spec_path: str, repeat: int, workers: int | None) -> dict[str, tuple[float, float | None]]:
    """{stage: (median wall s, median CPU s or None)}."""
    from rftc.commands.build import documents
    from rftc.pipeline import certified_design, generate, verify
    from rftc.reporting.finite_time import claim_figures
    from rftc.reporting.robustness import sensor_robustness
    from rftc.reporting.sections import experiment_sections
    from rftc.verification.pool import Pool, call
    from rftc.verification.studies.finite_time import finite_time_study
    from rftc.verification.studies.suite import run_suite, suite_tasks

    design = certified_design(spec_path)
    baseline = design.baseline()
    spec_text = Path(spec_path).read_text(encoding="utf-8")
    c_files = {d.name: generate(d) for d in (design, baseline)}
    tasks = suite_tasks(design)
    with Pool(workers) as warm:  # the plant's C and the CasADi functions, built once outside the stages
        reports = verify(design, c_files=c_files, pool=warm)
        suite = run_suite(design, pool=warm)
        study = finite_time_study(design)

    def on_pool(fns: list[Callable[[], object]]) -> Callable[[], object]:
        def run() -> object:
            with Pool(workers) as pool:
                return pool.map(call, fns)

        return run

    def verify_stage() -> object:
        with Pool(workers) as pool:
            return verify(design, c_files=c_files, pool=pool)

    def robustness_stage() -> object:
        with Pool(workers) as pool:
            return sensor_robustness(design, spec_text, pool=pool)

    def figures_and_documents() -> object:
        # every figure on the pool (the build draws the claim's in the study's task, and
        # writes the text while the workers draw); no robustness figure, as before
        with Pool(workers) as pool:
            sections, jobs = experiment_sections(suite)
            jobs = {**jobs, **claim_figures(study)}
            figures = dict(zip(jobs, pool.map(call, jobs.values())))
            return documents(design, spec_text, c_files, reports, suite, study, None, None, sections, figures)

    stages: dict[str, Callable[[], object]] = {
        "verify": verify_stage,
        "experiments": on_pool([*tasks.comparisons, *tasks.sweep]),
        "bisection": on_pool(list(tasks.intervals)),
        "finite-time study": lambda: finite_time_study(design),
        "robustness": robustness_stage,
        "figures + documents": figures_and_documents,
    }
    results: dict[str, tuple[float, float | None]] = {}
    for name, fn in stages.items():
        runs = [_timed(fn) for _ in range(repeat)]
        results[name] = (statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs))
    results["imports"] = (statistics.median(_fresh([sys.executable, "-c", IMPORTS]) for _ in range(repeat)), None)
    linear = [
        float(subprocess.run([sys.executable, "-c", LINEAR.format(spec=spec_path)], check=True, capture_output=True, text=True, cwd=ROOT).stdout)
        for _ in range(repeat)
    ]
    results["linear"] = (statistics.median(linear), None)
    with tempfile.TemporaryDirectory(prefix="rftc-bench-build-") as tmp:
        cmd = [sys.executable, "-c", "from rftc.cli import run; run()", "build", spec_path, "-o", tmp, "--force"]
        results["total"] = (statistics.median(_fresh(cmd) for _ in range(repeat)), None)
        results["total, --sensor-realisations 0"] = (statistics.median(_fresh([*cmd, "--sensor-realisations", "0"]) for _ in range(repeat)), None)
    return results


def print_table(results: dict[str, tuple[float, float | None]]) -> None:
    print(f"{'stage':<62}{'issue s':>9}{'now s':>8}{'now CPU s':>11}")
    for key, old in ISSUE_TABLE.items():
        wall, cpu = results[key]
        print(f"{LABELS[key]:<62}{'–' if old is None else f'{old:.2f}':>9}{wall:>8.2f}{'' if cpu is None else f'{cpu:.2f}':>11}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "examples" / "paper-manipulator.toml"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as the CLI sets them, before numpy loads
        os.environ.setdefault(name, "1")
    from rftc.verification.pool import Pool, available_cores

    with Pool(args.workers) as pool:
        workers = pool.workers
    load = os.getloadavg()
    print(f"python {platform.python_version()}, {platform.machine()}, {available_cores()} cores, {workers} workers, load average {load[0]:.2f} (1 min)")
    print_table(measure(args.spec, args.repeat, args.workers))
    print(f"load average after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
