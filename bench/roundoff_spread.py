"""Where verification/reference/roundoff.py's SAFETY comes from: C and extra reference runs against the spread.

Run: python bench/roundoff_spread.py [--ts 1e-3,2e-3] [--scalars double,float] [--extra 8]

For every chain design of the verify test matrix (n, m ∈ 1..4 and 2 + 8, the test
suite's spec: law poles −10, observer poles −40, ι = −2/(2N+1), 1 s, default chain rig)
the spread of ``roundoff.Spread`` (the reference with its measurement rounded to the C
scalar's resolution, OFFSETS) is set against (a) the generated C's own deviation, (b)
EXTRA further reference runs rounded with other offsets, each measured as the check
measures the C. Printed per design: the spreads and the largest ratio deviation/spread
for the closed loop, the band and the free-running replay (free: double only, the float
replay is information). A ratio above SAFETY would be a false failure of rftc verify;
the closing line gives the largest ratio over all designs and realisations.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from report import table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from spec_docs import minimal_doc  # noqa: E402

from rftc.designer.codegen import generate_files  # noqa: E402
from rftc.designer.design import derive  # noqa: E402
from rftc.designer.spec.model import parse_spec  # noqa: E402
from rftc.verification.experiments import error_band, experiment_signals, paper_experiment, rig_plant, run_experiment  # noqa: E402
from rftc.verification.harness.build import build_library  # noqa: E402
from rftc.verification.harness.files import write_tree  # noqa: E402
from rftc.verification.harness.loop import c_closed_loop, replay  # noqa: E402
from rftc.verification.reference.loop import simulate  # noqa: E402
from rftc.verification.reference.roundoff import SAFETY, Spread, band_deviation, free_deviation, max_rel, playback, rounded, with_rounded_sensor  # noqa: E402

ORDERS = [(n, m) for n in range(1, 5) for m in range(1, 5)] + [(2, 8)]


def study(n: int, m: int, ts: str, scalar: str, extra: int) -> tuple[list[str], float]:
    doc = minimal_doc(n, m)
    doc["sampling"]["period"] = ts
    doc["rig"] = {"kind": "chain", "duration": 1}
    doc["codegen"] = {"scalar": scalar}
    design = derive(parse_spec(doc))
    exp = paper_experiment(design.spec, 1)
    ref = run_experiment(design, exp)
    plant, signals = rig_plant(design.spec), experiment_signals(design.spec, exp)
    inside = (ref.t >= exp.band_window[0]) & (ref.t <= exp.band_window[1])
    ref_band = error_band(ref, exp.band_window, exp.channel)
    spread = Spread(design, plant, signals, ref, exp.band_window, ref_band, exp.channel.scale, scalar)
    with tempfile.TemporaryDirectory() as tmp:
        write_tree(Path(tmp), generate_files(design))
        lib = build_library(Path(tmp), design.name, plant.model)
        runs = [c_closed_loop(lib, plant, signals)]
        free = replay(lib, ref.y, ref.r)
    offsets = [(2 * i + 1) / (2 * extra) + 1 / 64 for i in range(extra)]  # never on the spread's k/8
    controller = spread._controller
    runs += [simulate(controller, with_rounded_sensor(plant, spread.quantum, f), signals) for f in offsets]
    free_runs = [free] + [playback(controller, rounded(ref.y, spread.quantum, f), ref.t, ref.r) for f in offsets]
    cl = [float(max_rel(r.output, ref.output, 1.0)) for r in runs]
    bd = [band_deviation(ref_band, error_band(r, exp.band_window, exp.channel)) for r in runs]
    fr = [float(free_deviation(ref, r.xhat, r.u).max()) for r in free_runs]
    ratios = [max(cl) / spread.closed_loop, max(bd) / spread.error_band]
    if scalar == "double":
        ratios.append(max(fr) / spread.free)
    assert np.all(np.isfinite(ref.output[inside]))
    row = [
        f"{n} {m} {scalar} {ts}",
        f"{spread.closed_loop:.1e}",
        f"{cl[0] / spread.closed_loop:.2f}",
        f"{max(cl[1:]) / spread.closed_loop:.2f}",
        f"{spread.error_band:.1e}",
        f"{bd[0] / spread.error_band:.2f}",
        f"{max(bd[1:]) / spread.error_band:.2f}",
        f"{spread.free:.1e}" if scalar == "double" else "-",
        f"{fr[0] / spread.free:.2f}" if scalar == "double" else "-",
        f"{max(fr[1:]) / spread.free:.2f}" if scalar == "double" else "-",
    ]
    return row, max(ratios)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ts", default="1e-3,2e-3")
    parser.add_argument("--scalars", default="double,float")
    parser.add_argument("--extra", type=int, default=8, help="further reference runs per design")
    args = parser.parse_args()
    rows, worst = [], 0.0
    for scalar in args.scalars.split(","):
        for ts in args.ts.split(","):
            for n, m in ORDERS:
                row, ratio = study(n, m, ts, scalar, args.extra)
                rows.append(row)
                worst = max(worst, ratio)
    header = ["n m scalar Ts", "cl spread", "C/spread", f"{args.extra} refs", "band spread", "C", "refs", "free spread", "C", "refs"]
    table("Deviation / spread of the C and of further reference runs (1 s, default chain rig)", header, rows)
    print(f"# largest ratio over every design and realisation: {worst:.2f} (SAFETY = {SAFETY:g}: margin {SAFETY / worst:.1f})")


if __name__ == "__main__":
    main()
