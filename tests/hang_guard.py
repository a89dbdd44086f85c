"""The one wall-clock limit a test may put on a subprocess: a guard against a hang, not a
measure of speed.

A limit a busy machine can break makes a test fail for the machine, not for the code
(tests/test_bench_smoke.py's 120 s limits killed the benchmark at a load average of 10-19
on 2 cores, where it passes alone). ``HANG_S`` is far above any run's time under load; a
process still running after it is hung. ``RFTC_TEST_HANG_S`` changes it (never lower it to
make a timing claim: timings come from bench/).
"""

from __future__ import annotations

import os

HANG_S = float(os.environ.get("RFTC_TEST_HANG_S", "1800"))
