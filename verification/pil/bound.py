"""How far the board's closed loop may be from the host C's: the loop's answer to libm.

The board and the host compile the same ``NAME.c`` at ``-std=c99`` (no contraction of
a·b + c into a fused multiply-add), both in IEEE single or double with round to nearest
and no ``-ffast-math``: every +, −, ×, ÷, comparison and conversion rounds the same on
both. What differs is libm: ``pow``/``powf`` (and ``fabs``, ``copysign``, which are exact)
come from newlib on the board and from glibc on the host, two algorithms each within
ULP_BOUND units in the last place of the exact power, so apart by up to 2·ULP_BOUND
ulp per call. (tests/test_target_cortex.py shows the rest: with one pow for both, the
replays are the same bits.)

So the closed loop on the board is the host loop with every power's result moved by at
most 2·ULP_BOUND ulp. How far that moves the output is a property of the loop (a
finite-time observer amplifies round-off, ``roundoff.py``), and it is measured here on
the host: the generated C is compiled with every pow/powf result (its calls renamed after <math.h>) moved by a pseudo-random
whole number of ulp in [−2·ULP_BOUND, 2·ULP_BOUND] (``rftc_ulp_pow``), and the loop run
REALISATIONS times, each with its own seed. The bound is SAFETY (``roundoff.SAFETY``) ×
the largest deviation of these runs' outputs from the unperturbed host loop: the board
is asked to agree with the host as well as the host agrees with itself under the same
kind of difference. It is floored at FLOOR of the output's range, a difference no
output of a float or double loop can be asked to resolve beneath.
"""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design
from rftc.verification.harness.build import build_library, law_after_observe
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.plants.model import Plant
from rftc.verification.reference.loop import Signals, Trajectory
from rftc.verification.reference.roundoff import SAFETY

#: ulp of the exact power within which each libm's pow and powf round (glibc documents
#: < 1 ulp for both; newlib's are fdlibm's (powf: on cores without a double FPU) or
#: Arm's optimized-routines (double, and powf with a double FPU), each < 1 ulp)
ULP_BOUND = 1
REALISATIONS = 4
FLOOR = {"double": 2.0**-52, "float": 2.0**-23}

_PERTURBED_POW = r"""
/* rftc PIL bound (verification/pil/bound.py): pow and powf moved by a pseudo-random
   whole number of ulp in [-SPAN, SPAN], the same sequence for the same seed. */
#undef pow
#undef powf
double pow(double, double);
float powf(float, float);
double nextafter(double, double);
float nextafterf(float, float);
#define SPAN @SPAN@
static unsigned long long rftc_ulp_state;
void rftc_ulp_seed(unsigned long long seed) { rftc_ulp_state = seed * 0x9E3779B97F4A7C15ull + 1; }
static int rftc_ulp_draw(void)
{
    unsigned long long z = (rftc_ulp_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (int)(z % (2 * SPAN + 1)) - SPAN;
}
double rftc_ulp_pow(double x, double a)
{
    double v = pow(x, a);
    int k = rftc_ulp_draw();
    for (; k > 0; --k) v = nextafter(v, HUGE_VAL);
    for (; k < 0; ++k) v = nextafter(v, -HUGE_VAL);
    return v;
}
float rftc_ulp_powf(float x, float a)
{
    float v = powf(x, a);
    int k = rftc_ulp_draw();
    for (; k > 0; --k) v = nextafterf(v, HUGE_VALF);
    for (; k < 0; ++k) v = nextafterf(v, -HUGE_VALF);
    return v;
}
"""


def libm_spread(design: Design, plant: Plant, signals: Signals, host: Trajectory, realisations: int = REALISATIONS) -> np.ndarray:
    """max |output − host.output| of each perturbed run (model units), the design's own generated C."""
    files = generate_files(design)
    source = f"{design.name}.c"
    head = "#include <math.h>\n"
    if head not in files[source]:
        raise ValueError(f"{source} does not include <math.h> on a line of its own")
    renamed = head + "#define pow rftc_ulp_pow\n#define powf rftc_ulp_powf\ndouble rftc_ulp_pow(double, double);\nfloat rftc_ulp_powf(float, float);\n"
    files[source] = files[source].replace(head, renamed, 1) + _PERTURBED_POW.replace("@SPAN@", str(2 * ULP_BOUND))
    with tempfile.TemporaryDirectory(prefix="rftc-pil-bound-") as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        lib = build_library(Path(tmp), design.name, plant.model, law_after_observe=law_after_observe(design))
    lib.lib.rftc_ulp_seed.argtypes = [ctypes.c_ulonglong]
    out = np.empty(realisations)
    for i in range(realisations):
        lib.lib.rftc_ulp_seed(i + 1)
        out[i] = float(np.abs(c_closed_loop(lib, plant, signals).output - host.output).max())
    return out


def loop_bound(design: Design, spread: np.ndarray, host: Trajectory) -> float:
    """SAFETY × the largest perturbed deviation, floored at FLOOR of the output's range."""
    scale = float(np.abs(host.output).max()) or 1.0
    return max(SAFETY * float(spread.max()), FLOOR[design.spec.codegen.scalar] * scale)
