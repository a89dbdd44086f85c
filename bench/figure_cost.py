"""What each figure of ``rftc build`` costs to draw: CPU time per figure job, as the pool runs it.

Run: python bench/figure_cost.py [--spec SPEC] [--repeat R] [--data FILE]

The build's figure jobs (the experiments', the sweep's, the finite-time claim's, the
sensor robustness') are made from one run of the example's suite, study and robustness
table, pickled as the build sends them to a worker, then each is unpickled and drawn R
times in this process (after one warm-up figure: matplotlib's first figure in a process
loads fonts and caches). CPU is ``time.process_time`` (median and range of R); "pickled"
is the job's size as it crosses the pipe. ``--data FILE`` keeps the suite, study and table
in FILE (computed once, ~10 s) so that a second run times the figures alone. Not a test:
numbers depend on the machine and on what else runs; the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import pickle
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _data(spec_path: str, path: str | None) -> dict[str, object]:
    if path and Path(path).exists():
        with open(path, "rb") as f:
            return pickle.load(f)
    from rftc.pipeline import certified_design
    from rftc.reporting.robustness import sensor_robustness
    from rftc.verification.pool import Pool
    from rftc.verification.studies.finite_time import finite_time_study
    from rftc.verification.studies.suite import run_suite

    design = certified_design(spec_path)
    with Pool() as pool:
        suite = run_suite(design, pool=pool)
        rob = sensor_robustness(design, Path(spec_path).read_text(encoding="utf-8"), pool=pool)
    data = {"suite": suite, "study": finite_time_study(design), "rob": rob, "names": (design.name, design.baseline().name)}
    if path:
        with open(path, "wb") as f:
            pickle.dump(data, f)
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(ROOT / "examples" / "paper-manipulator.toml"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--data", default=None, help="pickle of the suite, study and table: read if present, else written")
    args = parser.parse_args()
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    from rftc.reporting.finite_time import claim_figures
    from rftc.reporting.robustness import robustness_figures
    from rftc.reporting.sections import experiment_sections

    data = _data(args.spec, args.data)
    _, jobs = experiment_sections(data["suite"])  # type: ignore[arg-type]
    jobs = {**jobs, **claim_figures(data["study"]), **robustness_figures(data["rob"], data["names"])}  # type: ignore[arg-type]
    pickled = {path: pickle.dumps(job) for path, job in jobs.items()}
    pickle.loads(pickled[next(iter(pickled))])()  # warm-up
    print(f"load average {os.getloadavg()[0]:.2f} (1 min); CPU per figure job, median of {args.repeat}")
    print(f"{'figure':<36}{'pickled MB':>11}{'CPU s':>8}{'min':>7}{'max':>7}")
    total = 0.0
    for path, blob in pickled.items():
        times = []
        for _ in range(args.repeat):
            start = time.process_time()
            pickle.loads(blob)()
            times.append(time.process_time() - start)
        total += statistics.median(times)
        print(f"{path:<36}{len(blob) / 1e6:>11.2f}{statistics.median(times):>8.3f}{min(times):>7.3f}{max(times):>7.3f}")
    print(f"{'total':<36}{sum(map(len, pickled.values())) / 1e6:>11.2f}{total:>8.3f}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
