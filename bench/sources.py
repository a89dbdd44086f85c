"""C sources written by the benchmark: the naive hand-written-style step and the driver.

The naive step is what a careful engineer would type from eqs. (11) and (12) without
thinking about cost: one ``pow`` per power term (N observer terms + n law terms), each
as copysign(pow(|z|, a), z), then a forward-Euler update. It shares nothing with
the generated C but the C99 literal printer (``rftc.designer.targets.c99_print``) so that both see the
same constants.

The driver links all three implementations (rftc's ``NAME_step``, CasADi's ``cas_step``,
``naive_step``) into one program and feeds them the same precomputed inputs.
"""

from __future__ import annotations

from fractions import Fraction

from rftc.designer.design import Design
from rftc.designer.targets.c99_print import SCALARS, Scalar

NAIVE_FUNCTION = "naive_step"
#: inputs are tabulated once: P samples are one period of the reference, and the
#: state restarts at the start of each period (see the runners in the driver)
PERIOD_SAMPLES = 1024

_NAIVE = """\
#include <math.h>

typedef {ctype} real;

/* sig(z)^a = sign(z)|z|^a (Definition 1), one libm power call per term */
#define SIG(z, a) {copysign}({pow}({fabs}(z), (a)), (z))

/* u = law(x^, r) (eq. 12), then one Euler step of the observer (eq. 11); x is updated. */
real {fn}(real x[{N}], real y, const real r[{n1}])
{{
    real dx[{N}];
    real u, e;
    int j;
    u = {law};
    e = y - x[0];
{rhs}
    for (j = 0; j < {N}; ++j) x[j] += {ts} * dx[j];
    return u;
}}
"""


def _sig(z: str, power: Fraction, sc: Scalar) -> str:
    return z if power == 1 else f"SIG({z}, {sc.literal(power)})"


def naive_source(design: Design) -> str:
    """The naive C of ``design`` at its own scalar type."""
    sc = SCALARS[design.spec.codegen.scalar]
    n, N = design.n, design.N
    terms = [f"r[{n}]", f"x[{n}]"]
    terms += [f"{sc.literal(design.c[i])} * {_sig(f'(x[{i}] - r[{i}])', design.rho[i], sc)}" for i in range(n)]
    law = f"{sc.literal(1 / design.spec.psi0)} * ({terms[0]} - {' - '.join(terms[1:])})"
    rhs = []
    for k in range(1, N + 1):
        parts = [f"x[{k}]"] if k < N else []
        if k == n:
            parts.append(f"{sc.literal(design.spec.psi0)} * u")
        parts.append(f"{sc.literal(design.ell[k - 1])} * {_sig('e', design.varrho[k - 1], sc)}")
        rhs.append(f"    dx[{k - 1}] = {' + '.join(parts)};")
    return _NAIVE.format(
        ctype=sc.ctype,
        copysign=sc.copysign,
        pow=sc.pow,
        fabs=sc.fabs,
        fn=NAIVE_FUNCTION,
        N=N,
        n1=n + 1,
        law=law,
        rhs="\n".join(rhs),
        ts=sc.literal(design.spec.ts),
    )


#: The inputs and the three runners: shared by the host driver and the Cortex-M4F one
#: (bench/cortex_m4f.py), so both measure the same work.
_BODY = """\
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{name}.h"
#include "cas_step.h"

typedef {ctype} real;
#define NX {N}
#define NR {n1}
#define P {P}

real {naive}(real x[NX], real y, const real r[NR]);

static real Y[P], R[P][NR];

/* One period of q_r = A sin(wt) and its derivatives; y lags and differs from it and
 * carries a small deterministic noise, so every error term is nonzero and changes
 * sign irregularly (no branch pattern a CPU could learn from constant inputs). */
static void make_inputs(void)
{{
    const double ts = {ts}, w = 6.283185307179586 / (P * ts), a = 0.08726646259971647;
    unsigned long seed = 12345UL;
    int k, i;
    for (k = 0; k < P; ++k) {{
        double t = k * ts, scale = 1.0;
        seed = (seed * 1103515245UL + 12345UL) & 0x7fffffffUL;
        Y[k] = (real)(0.97 * a * sin(w * t - 0.05) + 1e-3 * a * ((double)seed / 0x7fffffff - 0.5));
        for (i = 0; i < NR; ++i, scale *= w) R[k][i] = (real)(a * scale * sin(w * t + i * 1.5707963267948966));
    }}
}}

/* Each runner does K steps and returns a checksum of u and x^. The state restarts
 * (init with y) at the start of every period of the inputs: y does not respond to u
 * here, so the xi^ integrators would otherwise drift without bound (u cancels xi^_0
 * in the observer, leaving the xi^ chain to integrate the mean of the error terms). */
static double run_rftc(long K)
{{
    {name}_state s;
    double acc = 0;
    long k;
    for (k = 0; k < K; ++k) {{
        const int j = (int)(k & (P - 1));
        if (j == 0) {name}_init(&s, Y[0]);
        acc += fabs((double){name}_step(&s, Y[j], R[j]));
    }}
    return acc + s.xhat[0];
}}

static double run_casadi(long K)
{{
    const casadi_real *arg[cas_step_SZ_ARG + 1];
    casadi_real *res[cas_step_SZ_RES + 1];
    casadi_int iw[cas_step_SZ_IW + 1];
    casadi_real w[cas_step_SZ_W + 1];
    real xa[NX], xb[NX], *cur = xa, *next = xb, *tmp, u, y;
    double acc = 0;
    long k;
    arg[1] = &y;
    res[0] = &u;
    for (k = 0; k < K; ++k) {{
        const int j = (int)(k & (P - 1));
        if (j == 0) {{ memset(cur, 0, sizeof xa); cur[0] = Y[0]; }}
        y = Y[j];
        arg[0] = cur;
        arg[2] = R[j];
        res[1] = next;
        cas_step(arg, res, iw, w, 0);
        tmp = cur; cur = next; next = tmp;  /* CasADi may not alias inputs and outputs */
        acc += fabs((double)u);
    }}
    return acc + cur[0];
}}

static double run_naive(long K)
{{
    real x[NX];
    double acc = 0;
    long k;
    for (k = 0; k < K; ++k) {{
        const int j = (int)(k & (P - 1));
        if (j == 0) {{ memset(x, 0, sizeof x); x[0] = Y[0]; }}
        acc += fabs((double){naive}(x, Y[j], R[j]));
    }}
    return acc + x[0];
}}

typedef double (*runner)(long);
static const char *const NAMES[3] = {{"rftc", "casadi", "naive"}};
static const runner RUNNERS[3] = {{run_rftc, run_casadi, run_naive}};

"""

_DRIVER = """\
#define _POSIX_C_SOURCE 199309L
#include <time.h>
{body}
static double now_ns(void)
{{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}}

/* count VARIANT K: K steps of one variant (run under callgrind), prints the checksum.
 * time K REPS: REPS rounds, each timing K steps of every variant in turn. */
int main(int argc, char **argv)
{{
    int v, rep;
    long K;
    make_inputs();
    if (argc == 4 && strcmp(argv[1], "count") == 0) {{
        K = atol(argv[3]);
        for (v = 0; v < 3; ++v)
            if (strcmp(argv[2], NAMES[v]) == 0) {{ printf("checksum %s %.17g\\n", NAMES[v], RUNNERS[v](K)); return 0; }}
        return 2;
    }}
    if (argc == 4 && strcmp(argv[1], "time") == 0) {{
        K = atol(argv[2]);
        for (v = 0; v < 3; ++v) printf("checksum %s %.17g\\n", NAMES[v], RUNNERS[v](K));  /* warm-up */
        for (rep = 0; rep < atoi(argv[3]); ++rep)
            for (v = 0; v < 3; ++v) {{
                double t0 = now_ns(), sum = RUNNERS[v](K), t1 = now_ns();
                printf("ns %s %.6g %.17g\\n", NAMES[v], (t1 - t0) / K, sum);
            }}
        return 0;
    }}
    fprintf(stderr, "usage: %s count rftc|casadi|naive K | time K REPS\\n", argv[0]);
    return 2;
}}
"""


def driver_body(design: Design) -> str:
    """The inputs and runners (``run_rftc``, ``run_casadi``, ``run_naive``, ``RUNNERS``) for ``design``."""
    return _BODY.format(
        name=design.name,
        ctype=SCALARS[design.spec.codegen.scalar].ctype,
        N=design.N,
        n1=design.n + 1,
        P=PERIOD_SAMPLES,
        naive=NAIVE_FUNCTION,
        ts=repr(float(design.spec.ts)),
    )


def driver_source(design: Design) -> str:
    """The host driver for ``design`` (its name and scalar type)."""
    return _DRIVER.format(body=driver_body(design))
