"""Derive-and-certify time per design for N = 4, 8, 12, 16 (import time excluded).

Run: python bench/design_time.py [--repeat R]
Each row is the median over R runs of parse + derive (gains, powers, Routh certificates,
exact root confirmation of the stated poles). Poles are stated as conjugate pairs and
reals with rational parts, the costliest form (it adds the exact multiplicity check).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

from designer.design import derive
from designer.spec import parse_spec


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


def measure(N: int, repeat: int) -> tuple[float, bool]:
    doc = spec_doc(N)
    times = []
    certified = False
    for _ in range(repeat):
        start = time.perf_counter()
        design = derive(parse_spec(doc))
        times.append(time.perf_counter() - start)
        certified = design.certified
    return statistics.median(times), certified


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 12, 16])
    args = parser.parse_args()
    print(f"# design time, {platform.python_implementation()} {platform.python_version()}, {platform.machine()}")
    print(f"{'N':>4} {'median ms':>10} {'certified':>10}")
    for N in args.sizes:
        seconds, certified = measure(N, args.repeat)
        print(f"{N:>4} {seconds * 1e3:>10.3f} {str(certified):>10}")


if __name__ == "__main__":
    main()
