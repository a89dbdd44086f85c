"""Observer settling on the exact chain, finite-time FTSO vs linear GPIO, n, m in 1..3.

Run: python bench/observer_settling.py [--ts 1/4000]
Prints, per (n, m), the settling times (every component within 2x its own floor for
good), the times to a common level (2x the larger of the two floors), and the floors
(error relative to max|truth|, worst over the last 1 s of a 4 s run) of x̂_0, ξ̂_0 and
the worst component. The same runs back tests/test_chain_observer.py.
"""

from __future__ import annotations

import argparse
from fractions import Fraction

from rftc.verification.chain import format_settling, settling_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ts", default="1/4000", help="sample period, e.g. 1/4000")
    ts = Fraction(parser.parse_args().ts)
    print(format_settling(settling_rows(ts), ts))


if __name__ == "__main__":
    main()
