"""Accuracy of the implicit scheme's Newton solve over |z|, against exact roots (mpmath).

Run: python bench/implicit_accuracy.py [--per-decade D]

For each design (the paper's and finite-time designs of other orders, double and float)
the generated C's ``NAME_observe`` is called from x̂ = 0, u = 0 with y = |z| for |z|
log-spaced over the range the generated code states (D per decade, plus every |z| where
two single-term bounds of the Newton start cross). From x̂ = 0 the new estimate is
x̂⁺_j = Ts·(x̂⁺_{j+1} + ℓ_{j+1}·sig(e)^((j+1)ι+1)), sums of positive terms, so each
component is compared relative to itself with the exact x̂⁺ (the root of backward
Euler's scalar equation by mpmath at 60 digits, then the same sums). Printed per design:
the Newton count, the range, the worst relative error of any component over the range
(and at which |z|), and the same for a C built with one iteration fewer.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
from fractions import Fraction
from pathlib import Path

import mpmath as mp
import numpy as np
import report
from step_cost import EXAMPLE, order_spec

from rftc.designer.design import Design, derive
from rftc.designer.implicit import chain_solve, crossings
from rftc.designer.spec.model import Spec, load_spec
from rftc.verification.harness.build import build_library

mp.mp.dps = 60


def exact_step(design: Design, w: float) -> list[mp.mpf]:
    """x̂⁺ from x̂ = 0, u = 0, y = w, by mpmath's root of the scalar equation."""
    ts = mp.mpf(design.spec.ts.numerator) / design.spec.ts.denominator
    ell = [mp.mpf(v.numerator) / v.denominator for v in design.ell]
    powers = [mp.mpf(v.numerator) / v.denominator for v in design.varrho]
    big_n, z = design.N, mp.mpf(w)
    a = [ts**k * ell[k - 1] for k in range(1, big_n + 1)]
    # in λ = ln e the equation is smooth and monotone: bisect between the bounds |e| ≤ |z|
    # and |e| ≥ min_k (|z|/((N+1)·a_k))^(1/(kι+1)) (some term is at least |z|/(N+1))
    lo = min([mp.log(z / (big_n + 1))] + [(mp.log(z / ((big_n + 1) * a[k]))) / powers[k] for k in range(big_n)])
    hi = mp.log(z)
    for _ in range(220):
        mid = (lo + hi) / 2
        g = mp.exp(mid) + sum(a[k] * mp.exp(powers[k] * mid) for k in range(big_n))
        lo, hi = (lo, mid) if g > z else (mid, hi)
    lam = (lo + hi) / 2
    out = [mp.mpf(0)] * big_n
    for j in range(big_n - 1, -1, -1):
        out[j] = ts * ((out[j + 1] if j < big_n - 1 else 0) + ell[j] * mp.exp(powers[j] * lam))
    return out


def worst_error(design: Design, c_dir: Path, points: np.ndarray, exact: list[list[mp.mpf]]) -> tuple[float, float]:
    lib = build_library(c_dir, design.name)
    worst, where = 0.0, 0.0
    state = lib.init(0.0)
    for w, ref in zip(points, exact):
        for j in range(lib.nx):
            state.xhat[j] = 0.0
        lib.observe(state, float(w), 0.0)
        dev = max(float(abs((mp.mpf(float(g)) - r) / r)) for g, r in zip(state.xhat, ref))
        if dev > worst:
            worst, where = dev, float(w)
    return worst, where


def _write(design: Design, folder: Path, fewer: bool) -> Path:
    from rftc.designer.codegen import generate_files

    folder.mkdir(parents=True)
    files = generate_files(design)
    if fewer:
        sol = chain_solve(design, design.spec.ts, design.spec.codegen.scalar)
        old = f"for (i = 0; i < {sol.iterations}; ++i)"
        assert old in files[f"{design.name}.c"]
        files[f"{design.name}.c"] = files[f"{design.name}.c"].replace(old, f"for (i = 0; i < {sol.iterations - 1}; ++i)")
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def _implicit(spec: Spec, scalar: str) -> Design:
    return derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scheme="implicit", scalar=scalar)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-decade", type=int, default=4, help="|z| points per decade (plus the crossings)")
    args = parser.parse_args()
    specs = [("paper FT (2,3)", load_spec(EXAMPLE)), ("FT (1,1)", order_spec(1, 1)), ("FT (3,4)", order_spec(3, 4)), ("FT (4,6)", order_spec(4, 6))]
    specs.append(("paper FT (2,3), Ts = 1 ms", dataclasses.replace(load_spec(EXAMPLE), ts=Fraction(1, 1000))))
    rows = []
    with tempfile.TemporaryDirectory(prefix="rftc-bench-") as tmp:
        for i, (label, spec) in enumerate(specs):
            for scalar in ("double", "float"):
                design = _implicit(spec, scalar)
                sol = chain_solve(design, design.spec.ts, scalar)
                low, high = sol.z_range
                decades = math.log10(high) - math.log10(low)
                points = np.concatenate(
                    [np.logspace(math.log10(low), math.log10(high), int(decades * args.per_decade) + 1), np.array(crossings(sol, low, high))]
                )
                points = np.unique(points[(points >= low) & (points <= high)])
                if scalar == "float":
                    points = points.astype(np.float32).astype(float)
                exact = [exact_step(design, w) for w in points]
                folder = Path(tmp) / f"{i}{scalar}"
                err, at = worst_error(design, _write(design, folder / "ok", False), points, exact)
                err1, at1 = worst_error(design, _write(design, folder / "fewer", True), points, exact)
                rows.append(
                    [label, scalar, str(sol.iterations), f"[{low:.0e}, {high:.0e}]", str(points.size), f"{err:.2e}", f"{at:.1e}", f"{err1:.2e}", f"{at1:.1e}"]
                )
    report.table(
        "implicit solve from x^ = 0 against mpmath: worst relative error of any component of x^+ over |z|",
        ["design (n,m)", "scalar", "Newton", "|z| range", "points", "worst", "at |z|", "one fewer", "at |z|"],
        rows,
    )


if __name__ == "__main__":
    main()
