"""A hand-written stand-in for the generated C, for testing the loader (test double only).

It implements the C API of DESIGN.md §5 for any design, straight from eq. (11)/(12),
with loops over constant tables; it is *not* the project's generated code and is only
ever written into a test's temporary folder. ``mutation`` plants one known fault.
"""

from __future__ import annotations

from pathlib import Path

from rftc.designer.design import Design
from rftc.verification.harness.files import write_tree

_H = """#ifndef @U@_H
#define @U@_H
#ifndef @U@_REAL
#define @U@_REAL double
#endif
typedef @U@_REAL @P@_real;
#define @U@_N @N@
#define @U@_M @M@
#define @U@_NX @NX@
typedef struct { @P@_real xhat[@U@_NX]; @P@_real u; unsigned long faults; int fault; int rejects; @P@_real xhat0_lo; } @P@_state;
void @P@_init(@P@_state *s, @P@_real y0);
@P@_real @P@_law(const @P@_state *s, const @P@_real r[@U@_N + 1]);
void @P@_observe(@P@_state *s, @P@_real y, @P@_real u);
@P@_real @P@_step(@P@_state *s, @P@_real y, const @P@_real r[@U@_N + 1]);
void @P@_run(@P@_state *s, long K, const @P@_real *y, const @P@_real *r, @P@_real *u);
#endif
"""

_C = """#include <math.h>
#include "@P@.h"
static const @P@_real C_[@U@_N] = {@C@};
static const @P@_real RHO[@U@_N] = {@RHO@};
static const @P@_real ELL[@U@_NX] = {@ELL@};
static const @P@_real PW[@U@_NX] = {@PW@};
static const @P@_real PSI0 = @PSI0@, TS = @TS@;
static @P@_real sig(@P@_real z, @P@_real a) {
    if (a == 1) return z;
    return z > 0 ? pow(z, a) : (z < 0 ? -pow(-z, a) : 0);
}
static void rhs(const @P@_real *x, @P@_real y, @P@_real u, @P@_real *d) {
    @P@_real e = y - x[0];
    int k;
    for (k = 0; k < @U@_NX; ++k) {
        d[k] = @SIGN@ELL[k] * sig(e, PW[k]);
        if (k + 1 < @U@_NX) d[k] += x[k + 1];
        if (k + 1 == @U@_N) d[k] += PSI0 * u;
    }
}
void @P@_init(@P@_state *s, @P@_real y0) {
    int k;
    for (k = 0; k < @U@_NX; ++k) s->xhat[k] = 0;
    s->xhat[0] = y0; s->u = 0; s->faults = 0; s->fault = 0; s->rejects = 0; s->xhat0_lo = 0;
}
@P@_real @P@_law(const @P@_state *s, const @P@_real r[@U@_N + 1]) {
    @P@_real v = r[@U@_N] - s->xhat[@U@_N], u;
    int i;
    for (i = 0; i < @U@_N; ++i) v -= C_[i] * sig(s->xhat[i] - r[i], RHO[i]);
    u = v / PSI0;
@SAT@    return u;
}
void @P@_observe(@P@_state *s, @P@_real y, @P@_real u) {
    @P@_real k1[@U@_NX], k2[@U@_NX], k3[@U@_NX], k4[@U@_NX], z[@U@_NX];
    int j;
    rhs(s->xhat, y, u, k1);
    if (@RK4@) {
        for (j = 0; j < @U@_NX; ++j) z[j] = s->xhat[j] + TS / 2 * k1[j];
        rhs(z, y, u, k2);
        for (j = 0; j < @U@_NX; ++j) z[j] = s->xhat[j] + TS / 2 * k2[j];
        rhs(z, y, u, k3);
        for (j = 0; j < @U@_NX; ++j) z[j] = s->xhat[j] + TS * k3[j];
        rhs(z, y, u, k4);
        for (j = 0; j < @U@_NX; ++j) s->xhat[j] += TS / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    } else {
        for (j = 0; j < @U@_NX; ++j) s->xhat[j] += TS * k1[j];
    }
}
@P@_real @P@_step(@P@_state *s, @P@_real y, const @P@_real r[@U@_N + 1]) {
    @P@_real u;
    int i;
    for (i = 0; i <= @U@_N; ++i) if (!isfinite(r[i])) break;
    if (!isfinite(y) || i <= @U@_N) { s->fault = 1; s->faults++; return s->u; }
    for (i = 0; i < @U@_NX; ++i) if (!isfinite(s->xhat[i])) break;
    if (i < @U@_NX) { /* restart from y (DESIGN.md section 3) */
        for (i = 1; i < @U@_NX; ++i) s->xhat[i] = 0;
        s->xhat[0] = y; s->rejects = 0; s->fault = 2; s->faults++; return s->u;
    }
@ORDER@    s->u = u; s->fault = 0;
    return u;
}
void @P@_run(@P@_state *s, long K, const @P@_real *y, const @P@_real *r, @P@_real *u) {
    long k;
    for (k = 0; k < K; ++k) u[k] = @P@_step(s, y[k], &r[k * (@U@_N + 1)]);
}
"""

LAW_THEN_OBSERVE = "    u = @P@_law(s, r);\n    @P@_observe(s, y, u);\n"
OBSERVE_THEN_LAW = "    @P@_observe(s, y, s->u);\n    u = @P@_law(s, r);\n"


def _list(values: object) -> str:
    return ", ".join(repr(float(v)) for v in values)  # type: ignore[attr-defined]


def write_fake_c(design: Design, out_dir: Path, mutation: str | None = None) -> Path:
    """Write ``<name>.h``/``<name>.c``; ``mutation`` in {None, "gain", "sign", "order"}."""
    spec = design.spec
    c = list(design.c)
    if mutation == "gain":
        c[0] *= 1 + 1e-6
    sat = ""
    if spec.controller.u_min is not None:
        sat += f"    if (u < {float(spec.controller.u_min)!r}) u = {float(spec.controller.u_min)!r};\n"
    if spec.controller.u_max is not None:
        sat += f"    if (u > {float(spec.controller.u_max)!r}) u = {float(spec.controller.u_max)!r};\n"
    subs = {
        "@C@": _list(c),
        "@RHO@": _list(design.rho),
        "@ELL@": _list(design.ell),
        "@PW@": _list(design.varrho),
        "@PSI0@": repr(float(spec.psi0)),
        "@TS@": repr(float(spec.ts)),
        "@SIGN@": "(k == 1 ? -1 : 1) * " if mutation == "sign" else "",
        "@SAT@": sat,
        "@RK4@": "1" if spec.codegen.scheme == "rk4" else "0",
        "@ORDER@": OBSERVE_THEN_LAW if mutation == "order" else LAW_THEN_OBSERVE,
        "@N@": str(design.n),
        "@M@": str(design.m),
        "@NX@": str(design.N),
    }
    files = {}
    for template, suffix in ((_H, "h"), (_C, "c")):
        text = template
        for key, value in subs.items():
            text = text.replace(key, value)
        files[f"{design.name}.{suffix}"] = text.replace("@P@", design.name).replace("@U@", design.name.upper())
    write_tree(out_dir, files)
    return out_dir
