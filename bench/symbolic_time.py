"""What the symbolic path adds to ``rftc design``: sympy's import and the formulas per N.

Run: python bench/symbolic_time.py [--repeat R]
For N = 4 … 12 (the observer in bandwidth form with κ stated, the controller n = 2), each
row is the median over R runs of deriving both families (expansion, fraction-free Routh
column, positivity proof, the paper comparison) in one process with sympy already loaded;
the import of sympy is timed once in a fresh interpreter. The goal of issue 16: import +
formulas ≤ 0.5 s for N ≤ 12.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import time
from fractions import Fraction

from rftc.designer.polynomials import Characteristic


def _import_seconds() -> float:
    code = "import time; t = time.perf_counter(); import sympy; print(time.perf_counter() - t)"
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    from rftc.designer.symbolic import with_printed

    imports = statistics.median(_import_seconds() for _ in range(3))
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"sympy import (fresh interpreter, median of 3): {imports * 1e3:.0f} ms\n")
    print(f"{'N':>3}{'formulas ms':>13}{'import + formulas ms':>22}  goal <= 500 ms")
    ctrl = Characteristic(2, bandwidth=Fraction(60), damping=Fraction(1), kappa=Fraction(60))
    for N in range(4, 13):
        obs = Characteristic(N, bandwidth=Fraction(120), damping=Fraction(1), kappa=Fraction(130), kappa_stated=True)
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            with_printed(ctrl, obs)
            times.append(time.perf_counter() - start)
        t = statistics.median(times)
        total = imports + t
        print(f"{N:>3}{t * 1e3:>13.1f}{total * 1e3:>22.1f}  {'met' if total <= 0.5 else 'NOT met'}")


if __name__ == "__main__":
    main()
