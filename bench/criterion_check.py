"""How well the coarse-sensor criterion (designer/sensor_check.py) predicts a sweep.

Run: python bench/criterion_check.py SWEEP_DIR SPEC [--chatter COUNTS]
Reads SWEEP_DIR/summary.json of an ``rftc sweep`` of SPEC, rebuilds every point's design,
and compares the criterion's verdict (coarse or not, from the design and its sensor alone)
with what the sweep measured: the median peak error in counts of the point's sensor. A
point "chatters" when it has a finite-time observer and a median peak error of at least
COUNTS counts (default 2; a linear loop limited by friction can sit above that without
chattering, so linear observers are not counted as chatter). Prints every point, then
the 2×2 table.
Not a test: it measures the criterion against whatever sweep it is given.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

from rftc.designer.design import derive
from rftc.designer.sensor_check import count_level, sensor_resolution
from rftc.sweeps.plan import build_point
from rftc.verification.plants.kinds import plant_kind


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("spec", type=Path)
    parser.add_argument("--chatter", type=float, default=2.0, help="median peak error in counts that counts as chatter (default 2)")
    args = parser.parse_args()
    summary = json.loads((args.sweep / "summary.json").read_text())
    base = tomllib.loads(args.spec.read_text())
    table = {(True, True): 0, (True, False): 0, (False, True): 0, (False, False): 0}
    print(f"{'Δ^ι':>6} {'R':>6} {'warn':>5} {'counts':>7}  point")
    rows = []
    for point in summary["points"]:
        spec = build_point(point["point"], base, point["values"]).spec
        design = derive(spec)
        delta = sensor_resolution(spec)
        median = point["peak_error"]["median"]
        if delta is None or median is None or not design.certified:
            continue
        level = count_level(design, delta)
        counts = median * plant_kind(spec).output.inverse / delta  # display unit -> model unit -> counts
        chatter = design.spec.observer.iota != 0 and counts >= args.chatter
        table[(level.coarse, chatter)] += 1
        rows.append((level.ratio, level.observer_gain, level.coarse, counts, point["values"]))
    for ratio, gain, coarse, counts, values in sorted(rows, key=lambda r: r[0]):
        print(f"{gain:6.2f} {ratio:6.2f} {int(coarse):>5} {counts:7.2f}  {values}")
    n = sum(table.values())
    print(f"\npoints: {n}; chatter = median peak error >= {args.chatter:g} counts with a finite-time observer")
    print(f"{'':>14}{'chatters':>10}{'does not':>10}")
    print(f"{'warned':>14}{table[(True, True)]:>10}{table[(True, False)]:>10}")
    print(f"{'not warned':>14}{table[(False, True)]:>10}{table[(False, False)]:>10}")
    right = table[(True, True)] + table[(False, False)]
    print(f"agreement: {right}/{n} = {right / n:.0%}" if n else "no points")


if __name__ == "__main__":
    main()
