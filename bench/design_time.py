"""Design time per size N: parse + derive + certify, and render (import time excluded).

Run: python bench/design_time.py [--repeat R] [--sizes N ...]
Each row is the median over R runs of parse + derive (gains, powers, Routh certificates,
exact root confirmation of the stated poles) and of rendering every generated file
(``generate_files``). Poles are stated as conjugate pairs and reals with rational
parts, the costliest form (it adds the exact multiplicity check). The first render in
a process also compiles the Jinja2 templates; ``cold_ms`` reports that once, and the
medians leave it out.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from dataclasses import dataclass

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec


def spec_doc(N: int, n: int = 2) -> dict:
    m = N - n
    return {
        "name": "bench",
        "plant": {"order": n, "input_gain": "1/4.15e-6"},
        "disturbance": {"order": m},
        "controller": {"rho": "7/10", "poles": ["-60", "-61"]},
        "observer": {"iota": f"-2/{2 * N + 1}", "poles": _decimal_poles(N)},
        "sampling": {"period": "1e-4"},
    }


def _decimal_poles(N: int) -> list[str]:
    out = []
    for k in range(N // 2):
        re_part, im_part = f"-{100 + 7 * k}.5", f"{20 + 3 * k}.25"
        out += [f"{re_part}+{im_part}j", f"{re_part}-{im_part}j"]
    if N % 2:
        out.append("-120")
    return out


@dataclass(frozen=True)
class DesignTime:
    """Medians in seconds over the repeats of one size."""

    N: int
    derive_s: float
    render_s: float
    total_s: float
    certified: bool


def measure(N: int, repeat: int) -> DesignTime:
    doc = spec_doc(N)
    derives, renders, totals = [], [], []
    certified = False
    for _ in range(repeat):
        start = time.perf_counter()
        design = derive(parse_spec(doc))
        certified = design.certified  # a property over the certificates derive built
        mid = time.perf_counter()
        generate_files(design)
        end = time.perf_counter()
        derives.append(mid - start)
        renders.append(end - mid)
        totals.append(end - start)
    return DesignTime(N, statistics.median(derives), statistics.median(renders), statistics.median(totals), certified)


def cold_ms() -> float:
    """The first derive + render of this process, template compilation included."""
    start = time.perf_counter()
    generate_files(derive(parse_spec(spec_doc(4))))
    return (time.perf_counter() - start) * 1e3


def collect(sizes: list[int], repeat: int) -> tuple[float, list[DesignTime]]:
    """The cold first run, then the medians of every size: call before anything else
    of the process renders, or the cold number is not cold."""
    cold = cold_ms()
    return cold, [measure(N, repeat) for N in sizes]


def print_table(cold: float, rows: list[DesignTime], repeat: int) -> None:
    print(f"# median of {repeat} runs; the first derive + render of the process (Jinja2 compiles the templates) took {cold:.1f} ms, not in the medians")
    print(f"{'N':>4} {'derive ms':>10} {'render ms':>10} {'total ms':>10} {'certified':>10}")
    for row in rows:
        print(f"{row.N:>4} {row.derive_s * 1e3:>10.3f} {row.render_s * 1e3:>10.3f} {row.total_s * 1e3:>10.3f} {str(row.certified):>10}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=list(range(4, 21)))
    args = parser.parse_args()
    print(f"# {platform.python_implementation()} {platform.python_version()}, {platform.machine()}")
    cold, rows = collect(args.sizes, args.repeat)
    print_table(cold, rows, args.repeat)


if __name__ == "__main__":
    main()
