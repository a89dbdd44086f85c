"""C sources written by the benchmark: the naive hand-written-style step and the driver.

The naive step is what a careful engineer would type from eqs. (11) and (12) without
thinking about cost: one ``pow`` per power term (N observer terms + n law terms), each
as copysign(pow(|z|, a), z), then a forward-Euler update. It shares nothing with
the generated C but the C99 literal printer (``rftc.designer.targets.c99.printer``) so that both see the
same constants. For the implicit scheme it is the same algorithm as the generated C (the
start as the least of N + 1 bounds, each a ``pow``; the fixed Newton count on
P(s) = s^q + Σ a_k s^(q−kp) with a ``pow`` per term of P and of P'; then the powers of e
each by ``pow``) in the current order, with the last u kept in x[N].

The driver links all three implementations (rftc's ``NAME_step``, CasADi's ``cas_step``,
``naive_step``) into one program and feeds them the same precomputed inputs.
"""

from __future__ import annotations

from fractions import Fraction

from rftc.designer.design import Design
from rftc.designer.implicit import chain_solve
from rftc.designer.targets.c99.printer import SCALARS, Scalar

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
real {fn}(real x[{N1}], real y, const real r[{n1}])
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


_NAIVE_IMPLICIT = """\
#include <math.h>

typedef {ctype} real;

#define SIG(z, a) {copysign}({pow}({fabs}(z), (a)), (z))

/* x^ = x^ + Ts*f(x^+, y, u_prev) (backward Euler, eq. 11), then u = law(x^) (eq. 12);
 * x[{N}] holds the last u. */
real {fn}(real x[{N1}], real y, const real r[{n1}])
{{
    real xp[{N}], p, dp, e, s, z, w;
    real u = x[{N}];
    int i;
    z = y - ({zsum});
{solve}
{back}
    for (i = 0; i < {N}; ++i) x[i] = xp[i];
    u = {law};
    x[{N}] = u;
    return u;
}}
"""


def _implicit_solve(design: Design, sc: Scalar) -> str:
    """C lines: e from z (Newton with a pow per term, or the closed form for ι = 0)."""
    sol = chain_solve(design, design.spec.ts, sc.ctype)
    a = [sc.literal(v) for v in sol.a]
    if sol.linear:
        return f"    e = z * {sc.literal(sol.inverse_gain)};\n    (void)p; (void)dp; (void)s; (void)w; (void)i;"
    lines = ["    w = fabs(z);", f"    s = {sc.pow}(w, {sc.literal(Fraction(1, sol.q))});"]
    for k in range(1, sol.N + 1):
        lines.append(f"    p = {sc.pow}(w / {a[k - 1]}, {sc.literal(Fraction(1, sol.degree(k)))}); if (p < s) s = p;")
    terms = " + ".join(f"{a[k - 1]} * {sc.pow}(s, {sol.degree(k)})" for k in range(1, sol.N + 1))
    slopes = " + ".join(f"{a[k - 1]} * {sol.degree(k)} * {sc.pow}(s, {sol.degree(k) - 1})" for k in range(1, sol.N + 1))
    lines.append(f"    for (i = 0; i < {sol.iterations}; ++i) {{")
    lines.append(f"        p = {sc.pow}(s, {sol.q}) + {terms} - w;")
    lines.append(f"        dp = {sol.q} * {sc.pow}(s, {sol.q - 1}) + {slopes};")
    lines.append("        if (w > 0) s -= p / dp;")
    lines.append("    }")
    lines.append(f"    e = (z < 0) ? -{sc.pow}(s, {sol.q}) : (z > 0) ? {sc.pow}(s, {sol.q}) : 0;")
    return "\n".join(lines)


def _implicit_back(design: Design, sc: Scalar) -> str:
    n, big_n, ts = design.n, design.N, sc.literal(design.spec.ts)
    lines = []
    for j in range(big_n - 1, -1, -1):
        parts = [f"x[{j}]", f"{ts} * ({sc.literal(design.ell[j])} * {_sig('e', design.varrho[j], sc)}"]
        if j == n - 1:
            parts[1] += f" + {sc.literal(design.spec.psi0)} * u"
        if j < big_n - 1:
            parts[1] += f" + xp[{j + 1}]"
        lines.append(f"    xp[{j}] = {parts[0]} + {parts[1]});")
    return "\n".join(lines)


def _sig(z: str, power: Fraction, sc: Scalar) -> str:
    return z if power == 1 else f"SIG({z}, {sc.literal(power)})"


def naive_source(design: Design) -> str:
    """The naive C of ``design`` at its own scalar type."""
    sc = SCALARS[design.spec.codegen.scalar]
    n, N = design.n, design.N
    terms = [f"r[{n}]", f"x[{n}]"]
    terms += [f"{sc.literal(design.c[i])} * {_sig(f'(x[{i}] - r[{i}])', design.rho[i], sc)}" for i in range(n)]
    law = f"{sc.literal(1 / design.spec.psi0)} * ({terms[0]} - {' - '.join(terms[1:])})"
    if design.spec.codegen.scheme == "implicit":
        ts = design.spec.ts
        zsum = " + ".join(
            f"{sc.literal(ts**i)} * ({f'x[{i}] + {sc.literal(ts * design.spec.psi0)} * u' if i == n - 1 else f'x[{i}]'})"
            if i
            else (f"x[0] + {sc.literal(ts * design.spec.psi0)} * u" if n == 1 else "x[0]")
            for i in range(N)
        )
        return _NAIVE_IMPLICIT.format(
            ctype=sc.ctype,
            copysign=sc.copysign,
            pow=sc.pow,
            fabs=sc.fabs,
            fn=NAIVE_FUNCTION,
            N=N,
            N1=N + 1,
            n1=n + 1,
            zsum=zsum,
            solve=_implicit_solve(design, sc),
            back=_implicit_back(design, sc),
            law=law,
        )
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
        N1=N + 1,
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

real {naive}(real x[NX + 1], real y, const real r[NR]);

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
    real xa[NX], xb[NX], *cur = xa, *next = xb, *tmp, u, y, u_prev = 0;
    double acc = 0;
    long k;
    arg[1] = &y;
    arg[3] = &u_prev;
    res[0] = &u;
    for (k = 0; k < K; ++k) {{
        const int j = (int)(k & (P - 1));
        if (j == 0) {{ memset(cur, 0, sizeof xa); cur[0] = Y[0]; u_prev = 0; }}
        y = Y[j];
        arg[0] = cur;
        arg[2] = R[j];
        res[1] = next;
        cas_step(arg, res, iw, w, 0);
        tmp = cur; cur = next; next = tmp;  /* CasADi may not alias inputs and outputs */
        u_prev = u;
        acc += fabs((double)u);
    }}
    return acc + cur[0];
}}

static double run_naive(long K)
{{
    real x[NX + 1];  /* x[NX]: the last u (the implicit scheme's current order needs it) */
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
