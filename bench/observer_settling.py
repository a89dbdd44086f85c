"""The finite-time claim on the exact chain: FTSO vs linear GPIO settling times and floors.

Run: python bench/observer_settling.py [--ts 1e-4] [--orders 1,2,3]

For every (n, m) of the chain designs of ``verification/studies/chain.py`` (law poles −10,
observer poles −40, ι = −2/(2N+1), ρ = 9/10) and for the paper's own design (n = 2,
m = 3, examples/paper-manipulator.toml) on the chain, ``verification/studies/finite_time.py``
gives each estimate's settling time to a common threshold (2× the larger of the two
floors) and its floor at Ts and Ts/2. Printed per design: the settling times of the
estimates the law uses and of all estimates, FTSO and GPIO, how many times sooner the
FTSO settles, each estimate's floor factor floor(Ts)/floor(Ts/2) and whether it lies in
[2, 2^(−r_k/ι)] (the section of the report says why). The goal of issue 17 closes it:
the FTSO settles >= 5x sooner than the GPIO at Ts = 1e-4 s for the bundled design's
orders (n = 2, m = 3). Deterministic: one run per design, no realisations to spread.
"""

from __future__ import annotations

import argparse
import math
import time
from fractions import Fraction
from pathlib import Path

from report import goal, table

from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.reporting.finite_time import ROUND_OFF, SLACK, within_bounds
from rftc.verification.studies.chain import chain_spec
from rftc.verification.studies.finite_time import FiniteTimeStudy, at_period, finite_time_study

ROOT = Path(__file__).resolve().parents[1]
GOAL_SPEEDUP = 5.0


def _t(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:.3f}"


def _x(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.1f}"


def row(label: str, s: FiniteTimeStudy) -> list[str]:
    factors = " ".join(f"{e.ft_floor_factor:.3g}" for e in s.estimates)
    judged = [within_bounds(e) for e in s.estimates]
    bounds = "yes" if all(j is not False for j in judged) else "NO: " + ",".join(e.label for e, j in zip(s.estimates, judged) if j is False)
    excess = max((max(2 / e.ft_floor_factor, e.ft_floor_factor / e.ft_bound) for e, j in zip(s.estimates, judged) if j is not None), default=0.0)
    return [
        label,
        _t(s.settle(False, True)),
        _t(s.settle(True, True)),
        _x(s.speedup(True)),
        _t(s.settle(False, False)),
        _t(s.settle(True, False)),
        _x(s.speedup(False)),
        factors,
        f"{max(excess, 1.0):.3f}",
        bounds,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ts", default="1e-4", help="sample period, e.g. 1e-4 or 1/4000")
    parser.add_argument("--orders", default="1,2,3", help="the n and m to run, e.g. 1,2,3")
    args = parser.parse_args()
    ts = Fraction(args.ts)
    orders = [int(v) for v in args.orders.split(",")]
    rows, studies = [], {}
    start = time.perf_counter()
    for n in orders:
        for m in orders:
            studies[n, m] = s = finite_time_study(derive(chain_spec(n, m, ts)))
            rows.append(row(f"chain {n} {m}", s))
    paper = derive(load_spec(ROOT / "examples" / "paper-manipulator.toml"))
    paper_study = finite_time_study(at_period(paper, ts))
    rows.append(row("paper 2 3", paper_study))
    header = [
        "design n m",
        "law FT [s]",
        "GPIO",
        "x sooner",
        "all FT [s]",
        "GPIO",
        "x sooner",
        "FT floor factors (x^_0 ... xi^_m-1)",
        "worst excess",
        "in bounds",
    ]
    table(
        f"Finite-time claim on the exact chain, Ts = {float(ts):g} s (floor factors at Ts/2 = {float(ts) / 2:g} s), {time.perf_counter() - start:.0f} s",
        header,
        rows,
    )
    print(
        f"# threshold per estimate: 2x the larger floor; law = x^_0..x^_(n-1), xi^_0; excess = how far the worst factor is outside "
        f"[2, 2^(-r_k/iota)] as a ratio (1 = inside; the report allows 1/{SLACK:g}); floors below {ROUND_OFF:g} are not judged"
    )
    bundled = studies.get((2, 3)) or finite_time_study(derive(chain_spec(2, 3, ts)))
    law, every = bundled.speedup(True), bundled.speedup(False)
    print(
        goal(
            f"FTSO settles >= {GOAL_SPEEDUP:g}x sooner than the GPIO at Ts = {float(ts):g} s, n = 2, m = 3 on the chain",
            law >= GOAL_SPEEDUP and every >= GOAL_SPEEDUP,
            f"estimates the law uses {law:.1f}x, all estimates {every:.1f}x (chain poles); the paper's gains: {paper_study.speedup(True):.1f}x, "
            f"{paper_study.speedup(False):.1f}x",
        )
    )


if __name__ == "__main__":
    main()
