"""CasADi's own C for the same step, the reference the generated C is measured against.

One SX Function ``cas_step: (xhat[N], y, r[n+1], u_prev) -> (u, xhat_next[N])`` is the
independent reference of ``rftc.verification.reference.law`` (eq. 12 for the law, eq. 11
for the observer, written from the paper and never from the generated C) with the
design's gains and powers put in as constants, then one forward-Euler step with y and u
held (DESIGN.md §3): the step a CasADi user would write. Nothing is shared between the
terms by hand: sig(z)^a = sign(z)*|z|^a for every power term, so CasADi sees N + n
separate power terms, exactly as written, and gets to optimise them itself.

CasADi's C code generator has no float-math mode: ``casadi_real = 'float'`` changes the
storage type (and ``real_min``), but the generated code still calls the double libm
functions (``pow``, ``fabs``, ``sqrt``), so a float build computes every power in double
and converts back. That is what CasADi can produce, and what is measured.

The implicit scheme's step (current order: x̂⁺ from y and u_prev, then u = law(x̂⁺)) is the
same algorithm as the generated C, written in SX as a CasADi user would: z, the start
from one log and one exp, the design's fixed number of Newton iterations on
P(s) = s^q + Σ a_k·s^(q−kp) with every power s^d written as such, then
sig(e)^(kι+1) = sign(z)·s^(q−kp) and the back substitution; CasADi simplifies and
generates it. (The reference's own bisection would be 64 halvings: no one would ship it.)
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca

from rftc.designer.design import Design
from rftc.designer.implicit import chain_solve
from rftc.verification.reference.law import ReferenceController, control_law, observer_update

#: name of the generated CasADi function (and of its C file, cas_step.c / cas_step.h)
FUNCTION = "cas_step"


def step_function(design: Design) -> ca.Function:
    """(xhat, y, r, u_prev) -> (u, xhat_next): forward Euler (eq. 12, then one Euler step of
    eq. 11; u_prev unused) or the implicit scheme in the current order."""
    spec = design.spec
    # the naive step the bench compares with is Euler without saturation: compute the same
    if spec.controller.u_min is not None or spec.controller.u_max is not None:
        raise ValueError("the CasADi step of the bench has no saturation; bench designs have none")
    if spec.codegen.scheme not in ("euler", "implicit"):
        raise ValueError("the CasADi step of the bench is forward Euler or the implicit scheme")
    ref = ReferenceController.from_design(design)
    s = ref.structure
    xhat, y, r, u_prev = ca.SX.sym("xhat", s.N), ca.SX.sym("y"), ca.SX.sym("r", s.n + 1), ca.SX.sym("u_prev")
    p = ca.SX(ca.DM(ref.params))  # constants: CasADi folds them into the expressions
    if spec.codegen.scheme == "implicit":
        xnext = implicit_update(design, xhat, y, u_prev)
        u = control_law(s, xnext, r, p)
    else:
        u = control_law(s, xhat, r, p)
        xnext = observer_update(s, xhat, y, u, p)
    return ca.Function(FUNCTION, [xhat, y, r, u_prev], [u, xnext], ["xhat", "y", "r", "u_prev"], ["u", "xhat_next"])


def _powers(design: Design, xhat: ca.SX, y: ca.SX, u: ca.SX) -> list[ca.SX]:
    """sig(e)^(kι+1), k = 1..N, at the root of the implicit step's scalar equation."""
    spec, n, big_n = design.spec, design.n, design.N
    sol = chain_solve(design, spec.ts, "double")
    h, a = float(spec.ts), [float(v) for v in sol.a]
    nested = xhat[big_n - 1]
    for i in range(big_n - 2, 0, -1):
        nested = xhat[i] + (h * float(spec.psi0) * u if i == n - 1 else 0) + h * nested
    z = y - xhat[0] - (h * float(spec.psi0) * u if n == 1 else 0) - h * nested
    if sol.linear:
        e = z * float(sol.inverse_gain)
        return [e] * big_n
    w = ca.if_else(z != 0, ca.fabs(z), 1)
    lw = ca.log(w)
    lam = lw / sol.q
    for k in range(1, big_n + 1):
        lam = ca.fmin(lam, (lw - math.log(a[k - 1])) / sol.degree(k))
    s = ca.exp(lam)
    for _ in range(sol.iterations):
        poly = s**sol.q + sum(a[k - 1] * s ** sol.degree(k) for k in range(1, big_n + 1))
        slope = sol.q * s ** (sol.q - 1) + sum(a[k - 1] * sol.degree(k) * s ** (sol.degree(k) - 1) for k in range(1, big_n + 1))
        s = s - (poly - w) / slope
    return [ca.sign(z) * s ** sol.degree(k) for k in range(1, big_n + 1)]


def implicit_update(design: Design, xhat: ca.SX, y: ca.SX, u: ca.SX) -> ca.SX:
    """x̂⁺ = x̂ + Ts·f(x̂⁺, y, u) by back substitution from the last equation up."""
    spec, n, big_n, h = design.spec, design.n, design.N, float(design.spec.ts)
    powers = _powers(design, xhat, y, u)
    ell = [float(v) for v in design.ell]
    rows: list[ca.SX] = [ca.SX(0)] * big_n
    for j in range(big_n - 1, -1, -1):
        k = ell[j] * powers[j] + (float(spec.psi0) * u if j == n - 1 else 0) + (rows[j + 1] if j < big_n - 1 else 0)
        rows[j] = xhat[j] + h * k
    return ca.vertcat(*rows)


def generate(design: Design, scalar: str, folder: Path) -> Path:
    """Write cas_step.c and cas_step.h into ``folder``; returns the .c path.

    ``scalar`` is passed as CodeGenerator's ``casadi_real`` option ("double" or "float").
    """
    generator = ca.CodeGenerator(f"{FUNCTION}.c", {"casadi_real": scalar, "with_header": True})
    generator.add(step_function(design))
    # generate() takes a path prefix, so the files land in folder, not the working dir
    generator.generate(f"{folder}/")
    return folder / f"{FUNCTION}.c"


def pow_terms(design: Design) -> int:
    """Power terms with a power ≠ 1 as the reference writes them: each is one libm power call."""
    return sum(1 for p in (*design.rho, *design.varrho) if p != 1)
