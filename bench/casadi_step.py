"""CasADi's own C for the same step, the reference the generated C is measured against.

One SX Function ``cas_step: (xhat[N], y, r[n+1]) -> (u, xhat_next[N])`` is the
independent reference of ``rftc.verification.reference`` (eq. 12 for the law, eq. 11
for the observer, written from the paper and never from the generated C) with the
design's gains and powers put in as constants, then one forward-Euler step with y and u
held (DESIGN.md §3): the step a CasADi user would write. Nothing is shared between the
terms by hand: sig(z)^a = sign(z)*|z|^a for every power term, so CasADi sees N + n
separate power terms, exactly as written, and gets to optimise them itself.

CasADi's C code generator has no float-math mode: ``casadi_real = 'float'`` changes the
storage type (and ``real_min``), but the generated code still calls the double libm
functions (``pow``, ``fabs``, ``sqrt``), so a float build computes every power in double
and converts back. That is what CasADi can produce, and what is measured.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from rftc.designer.design import Design
from rftc.verification.reference import ReferenceController, control_law, observer_update

#: name of the generated CasADi function (and of its C file, cas_step.c / cas_step.h)
FUNCTION = "cas_step"


def step_function(design: Design) -> ca.Function:
    """(xhat, y, r) -> (u, xhat_next): eq. (12), then one Euler step of eq. (11)."""
    spec = design.spec
    # the naive step the bench compares with is Euler without saturation: compute the same
    if spec.controller.u_min is not None or spec.controller.u_max is not None:
        raise ValueError("the CasADi step of the bench has no saturation; bench designs have none")
    if spec.codegen.scheme != "euler":
        raise ValueError("the CasADi step of the bench is forward Euler only")
    ref = ReferenceController.from_design(design)
    s = ref.structure
    xhat, y, r = ca.SX.sym("xhat", s.N), ca.SX.sym("y"), ca.SX.sym("r", s.n + 1)
    p = ca.SX(ca.DM(ref.params))  # constants: CasADi folds them into the expressions
    u = control_law(s, xhat, r, p)
    xnext = observer_update(s, xhat, y, u, p)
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
    """Power terms with a power ≠ 1 as the reference writes them: each is one libm power call."""
    return sum(1 for p in (*design.rho, *design.varrho) if p != 1)
