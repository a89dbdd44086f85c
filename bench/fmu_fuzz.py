"""Benchmark-size fuzz of the FMU's fmi2 calls under AddressSanitizer and UBSan.

Run: python bench/fmu_fuzz.py [--calls N] [--seeds S] [--smoke]

Builds tests/fmu_fuzz_driver.c against the FMU sources of the bundled example (double and
float) and of the chain example, and runs it from seeds 1..S with N random calls each
(random order, value references, values, start times, step sizes, saved and damaged
states; tests/fmu_fuzz_driver.c). Prints, per design and scalar, the calls made, how many
returned fmi2OK and fmi2Error, the CPU seconds, and any run that crashed, hung (a call
that did not return within 30 s) or tripped a sanitizer. The test suite runs one seed of
50,000 calls (tests/test_fmu_bounds.py). Everything compiled goes to a temporary folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import resource
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fmu_fuzz import build, run  # noqa: E402

from rftc.designer.design import derive  # noqa: E402
from rftc.designer.spec.model import load_spec  # noqa: E402


def designs():
    paper = load_spec(ROOT / "examples" / "paper-manipulator.toml")
    chain = load_spec(ROOT / "examples" / "chain-n3m2.toml")
    floated = dataclasses.replace(paper, name="paper_f", codegen=dataclasses.replace(paper.codegen, scalar="float"))
    return [("paper double", derive(paper)), ("paper float", derive(floated)), ("chain double", derive(chain))]


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=1_000_000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--smoke", action="store_true", help="1 seed of 20,000 calls per design")
    args = parser.parse_args()
    calls, seeds = (20_000, 1) if args.smoke else (args.calls, args.seeds)
    bad, total = 0, 0
    print("| design | seeds | calls | fmi2OK | fmi2Error | CPU s | failures |\n|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="rftc-fmu-fuzz-") as tmp:
        for label, design in designs():
            folder = Path(tmp) / label.replace(" ", "_")
            folder.mkdir()
            exe = build(design, folder)
            ok = err = 0
            failures = []
            start = children_cpu()
            for seed in range(1, seeds + 1):
                done = run(exe, design, calls, seed, timeout=max(600, calls / 100))
                match = re.match(r"fuzz: (\d+) calls, (\d+) fmi2OK, (\d+) fmi2Error", done.stdout)
                if done.returncode != 0 or match is None:
                    failures.append(f"seed {seed}: exit {done.returncode} {done.stderr.strip().splitlines()[-1:]}")
                    continue
                ok, err = ok + int(match[2]), err + int(match[3])
            total += calls * seeds
            bad += len(failures)
            print(f"| {label} | {seeds} | {calls * seeds} | {ok} | {err} | {children_cpu() - start:.1f} | {'; '.join(failures) or 'none'} |")
    print(f"\n{total} calls in all; {bad} failing runs")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
