"""CasADi's own C for the same step, the reference the generated C is measured against.

One SX Function ``cas_step: (xhat[N], y, r[n+1]) -> (u, xhat_next[N])`` is built from the
paper's equations the way a CasADi user would write them, independently of
designer/codegen.py: sig(z)^a = sign(z)*|z|^a for every power term (eq. 12 for the law,
eq. 11 for the observer), then one forward-Euler step with y and u held (DESIGN.md §3).
Nothing is shared between the terms by hand: CasADi sees N + n separate power terms,
exactly as written, and gets to optimise them itself.

CasADi's C code generator has no float-math mode: ``casadi_real = 'float'`` changes the
storage type (and ``real_min``), but the generated code still calls the double libm
functions (``pow``, ``fabs``, ``sqrt``), so a float build computes every power in double
and converts back. That is what CasADi can produce, and what is measured.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import casadi as ca

from rftc.designer.design import Design

#: name of the generated CasADi function (and of its C file, cas_step.c / cas_step.h)
FUNCTION = "cas_step"


def _sig(z: ca.SX, power: Fraction) -> ca.SX:
    """sig(z)^a = sign(z)*|z|^a (Definition 1); a power of 1 is written as z itself."""
    if power == 1:
        return z
    return ca.sign(z) * ca.fabs(z) ** float(power)


def step_function(design: Design) -> ca.Function:
    """(xhat, y, r) -> (u, xhat_next): eq. (12), then one Euler step of eq. (11)."""
    spec = design.spec
    if spec.controller.u_min is not None or spec.controller.u_max is not None:
        raise ValueError("the CasADi reference has no saturation; bench designs have none")
    if spec.codegen.scheme != "euler":
        raise ValueError("the CasADi reference is forward Euler only")
    n, N = design.n, design.N
    xhat = ca.SX.sym("xhat", N)
    y = ca.SX.sym("y")
    r = ca.SX.sym("r", n + 1)
    psi0 = float(spec.psi0)

    # eq. (12): u = psi0^-1 (r^(n) - sum c_{i+1} sig(x^_i - r^(i))^rho_{i+1} - xi^_0)
    feedback = 0
    for i in range(n):
        feedback += float(design.c[i]) * _sig(xhat[i] - r[i], design.rho[i])
    u = (r[n] - feedback - xhat[n]) * float(1 / spec.psi0)

    # eq. (11): equation k carries l_k sig(e)^(k iota + 1), psi0 u in equation n
    e = y - xhat[0]
    dx = []
    for k in range(1, N + 1):
        term = float(design.ell[k - 1]) * _sig(e, design.varrho[k - 1])
        if k < N:
            term = xhat[k] + term
        if k == n:
            term = term + psi0 * u
        dx.append(term)
    xnext = xhat + float(spec.ts) * ca.vertcat(*dx)
    return ca.Function(FUNCTION, [xhat, y, r], [u, xnext], ["xhat", "y", "r"], ["u", "xhat_next"])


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
    """Power terms with a power ≠ 1 as written above: each is one libm power call."""
    return sum(1 for p in (*design.rho, *design.varrho) if p != 1)
