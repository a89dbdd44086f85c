"""C99 of a multi-joint design (eq. 20): J joints' laws and observers coupled through M0(q).

Each joint's law (eq. 12, unit input gain: the commanded acceleration v_j) and observer
(eq. 11, fed the applied acceleration a_j) are printed by the single-joint
:class:`~rftc.designer.targets.c99.printer.C99Printer`, each with its own tag
(``NAME_j0_…``), so the law and the schemes live in one place. This module adds the
coupling: τ = M0(q)·v, saturation of each τ_j, and a = M0(q)⁻¹·τ_sat.

M0 is printed three ways (``rftc.designer.joints.Inertia``):

- *diagonal*: τ_j = v_j·M0_jj and a_j = τ_j·(1/M0_jj), the literals a single-joint
  design with ψ0 = 1/M0_jj uses, so a decentralised controller is J single-joint ones
  bit for bit (explicit schemes);
- *matrix*: the products with M0 and with its exact inverse (computed in Fractions at
  design time, rounded once per entry): no factorisation at run time;
- *model*: M0(q) at the measured q from the arm model's expressions (sympy, common
  subexpressions shared, ``rftc.designer.targets.c99.inertia``), then an unrolled square-root-free
  Cholesky (M0 = L·D·Lᵀ, SPD) solves for a: no heap, no loops, no sqrt.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.joints import JointsDesign
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.schemes import get_scheme
from rftc.designer.targets import BANNER_MARK, JointTarget, StateField
from rftc.designer.targets.c99.joints_tune import TUNABLE_STATE, joints_tunable_c
from rftc.designer.targets.c99.printer import SCALARS, C99Printer, SolveFunction, libm_names
from rftc.designer.targets.c99.target import _constants, pow_calls_per_step

#: ``NAME_state`` of a multi-joint design, member by member: the header declares it from
#: :func:`joints_state_layout` and ``rftc.verification`` mirrors it in ctypes from it
JOINTS_STATE = (
    StateField("xhat", "real", "NX", "the joints' estimates, one block per joint (above)"),
    StateField("u", "real", "J", "last applied torques (0 after init)"),
    StateField("faults", "unsigned long", None, "non-finite samples seen since init"),
    StateField("fault", "int", None, "1 if the last sample was non-finite, 2 if an estimate was (restarted)"),
)
#: the member a design with ``observer.innovation_limit`` on some joint appends
REJECTS = StateField("rejects", "int", "J", "samples each joint's innovation limit rejected in a row")
_GATED_FAULT = StateField("fault", "int", None, "1 if the last sample was non-finite, 2 if an estimate was (restarted), 3 if a y was rejected")


def _size(design: JointsDesign, length: str) -> str:
    """A member's size in the header: ``NAME_NX``, ``NAME_J``, ``NAME_J * NAME_N``, ``NAME_NP``."""
    upper = design.name.upper()
    return f"{upper}_J * {upper}_N" if length == "JN" else f"{upper}_{length}"


def gated(design: JointsDesign) -> bool:
    """True when some joint has ``observer.innovation_limit`` (outlier rejection, fault 3)."""
    return any(d.spec.observer.innovation_limit is not None for d in design.joints)


def joints_state_layout(design: JointsDesign) -> tuple[StateField, ...]:
    """The members of ``NAME_state``: the fixed ones, then those the design's features add
    (their offsets after the fixed ones, so a plain design's layout never changes). Sizes:
    ``NX``, ``J``, ``JN`` (J·n) and ``NP`` (J × the tunable parameters)."""
    out = JOINTS_STATE if not gated(design) else (*JOINTS_STATE[:3], _GATED_FAULT, REJECTS)
    return out + TUNABLE_STATE if design.joints[0].spec.codegen.tunable else out


def state_sizes(design: JointsDesign) -> dict[str, int]:
    """The sizes :func:`joints_state_layout` names, as numbers."""
    return {"NX": sum(d.N for d in design.joints), "J": design.J, "JN": design.J * design.n, "NP": design.J * len(design.joints[0].spec.codegen.tunable)}


@dataclass(frozen=True)
class JointContext:
    """One joint's printed pieces."""

    index: int
    tag: str
    nx: int
    offset: int
    n: int
    m: int
    constants: list[tuple[str, str]]
    rhs_lines: list[str]
    law_lines: list[str]
    update_lines: list[str]
    u_min: str | None
    u_max: str | None
    kind: str
    rows: list[str]
    math_lines: list[str]  # the libm wrappers this joint's lines call (C99Printer.math_lines)
    libm_used: frozenset[str]  # the libm functions those wrappers call (C99Printer.used)
    solve_functions: list[SolveFunction]  # the implicit stages' solves (none for explicit schemes)
    gate: str  # the C test |y_j - x^_j0| > limit_j (observer.innovation_limit), or ""
    max_rejects: int


def joint_printer(design: JointsDesign, j: int) -> C99Printer:
    """The printer of joint ``j`` (0-based, as ``[[rig.joints]]``): its constants and functions tagged ``NAME_jJ``."""
    pr = C99Printer(design.joints[j])
    pr.tag = f"{design.name}_j{j}"
    pr.estimate = "x"
    pr.nx_macro = pr.constant("NX")
    return pr


def _joint(design: JointsDesign, j: int, offset: int) -> JointContext:
    d = design.joints[j]
    pr = joint_printer(design, j)
    pr.ell = "L"  # codegen.tunable: the joint's block of s->ell, handed to its observer
    scheme = get_scheme(d.spec.codegen.scheme)
    consts = [(pr.constant("NX"), str(d.N))]
    consts += [(k, f"(({design.name}_real){v})") for k, v in _constants(d, pr) if not k.endswith("_INV_PSI0_")]
    ctrl = d.spec.controller
    limit = d.spec.observer.innovation_limit
    # x^_j0 as held before the step: s->xhat, not the law's or observer's slice
    gate = "" if limit is None else f"{pr.call('fabs', f'y[{j}] - s->xhat[{offset}]')} > {pr.constant('INNOVATION_LIMIT')}"
    rows = [
        f"c_1..c_{d.n} = {', '.join(map(ff, d.c))}; rho_1..rho_{d.n} = {', '.join(map(ff, d.rho))}",
        f"l_1..l_{d.N} = {', '.join(map(ff, d.ell))}",
        f"powers of eqs. 1..{d.N} = {', '.join(map(ff, d.varrho))}",
    ]
    if ctrl.u_min is not None or ctrl.u_max is not None:
        lo = "-inf" if ctrl.u_min is None else ff(ctrl.u_min)
        hi = "+inf" if ctrl.u_max is None else ff(ctrl.u_max)
        rows.append(f"tau_{j} in [{lo}, {hi}]")
    if limit is not None:
        rows.append(f"|y_{j} - x^_0| > {ff(limit)} rejects y_{j} (fault 3); {d.spec.observer.max_rejects} in a row restart")
    return JointContext(
        index=j,
        tag=pr.tag,
        nx=d.N,
        offset=offset,
        n=d.n,
        m=d.m,
        constants=consts,
        rhs_lines=pr.rhs_lines() if scheme.evaluations else [],
        law_lines=pr.law_lines(scaled=False),
        update_lines=pr.update_lines(scheme),
        solve_functions=pr.solve_functions(scheme),
        u_min=None if ctrl.u_min is None else pr.constant("U_MIN"),
        u_max=None if ctrl.u_max is None else pr.constant("U_MAX"),
        kind="linear GPIO + GPI (eq. 21)" if d.is_linear else "FTSO (eq. 11) + FTOF law (eq. 12)",
        rows=rows,
        gate=gate,
        max_rejects=d.spec.observer.max_rejects,
        math_lines=pr.math_lines(),  # after every line above is printed
        libm_used=pr.used(),
    )


def _products(target: str, matrix: list[list[str | None]], vector: str) -> list[str]:
    """``target[i] = Σ_j matrix[i][j]·vector[j]``, left to right, zero entries left out."""
    lines = []
    for i, row in enumerate(matrix):
        terms = [f"{c} * {vector}[{j}]" for j, c in enumerate(row) if c is not None]
        lines.append(f"{target}[{i}] = {' + '.join(terms) if terms else '0'};")
    return lines


def _ldl_lines(size: int, real: str) -> list[str]:
    """a = M⁻¹·tau for SPD M (``m``, row-major) by M = L·D·Lᵀ, unrolled: d_k, l_i_k, then
    forward substitution, division by D, back substitution."""
    lines = []
    for k in range(size):
        acc = f"m[{k * size + k}]"
        for p in range(k):
            acc += f" - l_{k}_{p} * l_{k}_{p} * d_{p}"
        lines.append(f"const {real} d_{k} = {acc};")
        for i in range(k + 1, size):
            acc = f"m[{i * size + k}]"
            for p in range(k):
                acc += f" - l_{i}_{p} * l_{k}_{p} * d_{p}"
            lines.append(f"const {real} l_{i}_{k} = ({acc}) / d_{k};")
    for i in range(size):
        acc = f"tau[{i}]"
        for p in range(i):
            acc += f" - l_{i}_{p} * z_{p}"
        lines.append(f"const {real} z_{i} = {acc};")
    for i in reversed(range(size)):
        acc = f"z_{i} / d_{i}"
        for p in range(i + 1, size):
            acc = f"{acc} - l_{p}_{i} * a[{p}]"
        lines.append(f"a[{i}] = {acc};")
    return lines


@dataclass(frozen=True)
class InertiaContext:
    kind: str
    constants: list[tuple[str, str]]
    model_lines: list[str]  # fill m[] from q[] (every kind: NAME_inertia)
    tau_lines: list[str]  # tau[] from v[] (and m[] for model)
    accel_lines: list[str]  # a[] from tau[] (and m[] for model)
    uses_q: bool
    words: str


def _inertia(design: JointsDesign) -> InertiaContext:
    name, big_j, upper = design.name, design.J, design.name.upper()
    sc = SCALARS[design.joints[0].spec.codegen.scalar]
    inertia = design.spec.inertia
    real = f"{name}_real"
    if inertia.kind == "model":
        if design.spec.model is None:
            raise ValueError("M0 = model needs the nominal arm (JointsSpec.model)")
        # sympy loads only for M0 = model: the target registry imports this module for every generate
        from rftc.designer.targets.c99.inertia import inertia_lines

        lines = inertia_lines(design.spec.model, lambda v: f"(({real}){sc.literal(v, 'an arm-model constant')})", real, sc.ctype)
        tau = [f"tau[{i}] = {' + '.join(f'm[{i * big_j + j}] * v[{j}]' for j in range(big_j))};" for i in range(big_j)]
        return InertiaContext("model", [], lines, tau, _ldl_lines(big_j, real), True, "M0(q) of the arm model at the measured q; a by M0 = L*D*L^T, unrolled")
    assert inertia.matrix is not None
    m0, inv = inertia.matrix, inertia.inverse()
    consts: list[tuple[str, str]] = []

    def macro(prefix: str, value: Fraction, i: int, j: int, what: str) -> str | None:
        if value == 0:
            return None
        key = f"{upper}_{prefix}_{i}_{j}_"
        consts.append((key, f"(({real}){sc.literal(value, what)})"))
        return key

    m_names = [[macro("M0", m0[i][j], i, j, f"plant.inertia[{i}][{j}]") for j in range(big_j)] for i in range(big_j)]
    inv_names = [[macro("INV_M0", inv[i][j], i, j, f"the inverse of plant.inertia, entry [{i}][{j}]") for j in range(big_j)] for i in range(big_j)]
    fill = [f"m[{i * big_j + j}] = {c if c is not None else f'({real})0'};" for i, row in enumerate(m_names) for j, c in enumerate(row)]
    if inertia.kind == "diagonal":
        # v·M0_jj and τ·(1/M0_jj): the single-joint law's v·INV_PSI0 and rhs' PSI0·u, bit for bit
        tau = [f"tau[{j}] = v[{j}] * {m_names[j][j]};" for j in range(big_j)]
        accel = [f"a[{j}] = tau[{j}] * {inv_names[j][j]};" for j in range(big_j)]
        words = "constant diagonal M0 (decentralised): tau_j = M0_jj*v_j, a_j = tau_j/M0_jj"
    else:
        tau = _products("tau", m_names, "v")
        accel = _products("a", inv_names, "tau")
        words = "constant M0; a = M0^-1*tau with the inverse computed exactly when generated"
    return InertiaContext(inertia.kind, consts, fill, tau, accel, False, words)


def _finite_test(design: JointsDesign) -> str:
    big_j, n = design.J, design.n
    return " + ".join([f"y[{j}] * 0" for j in range(big_j)] + [f"r[{k}] * 0" for k in range(big_j * (n + 1))])


def render_context(design: JointsDesign) -> Mapping[str, object]:
    """Everything ``templates/c99/joints.*.jinja`` print for ``design``."""
    spec = design.spec
    first = design.joints[0].spec
    sc = SCALARS[first.codegen.scalar]
    joints, offset = [], 0
    for j in range(design.J):
        joints.append(_joint(design, j, offset))
        offset += design.joints[j].N
    inertia = _inertia(design)
    scheme = get_scheme(first.codegen.scheme)
    # every joint's lines call the file's libm wrappers (C99Printer.call): print each once
    math_lines: list[str] = []
    for jt in joints:
        math_lines += [line for line in jt.math_lines if line not in math_lines]
    pows = sum(pow_calls_per_step(d) for d in design.joints)
    trig = [f"{fn}{sc.suffix}" for fn in ("sin", "cos") if any(f"{fn}{sc.suffix}(" in line for line in inertia.model_lines)]
    libm = [*libm_names(sc, frozenset().union(*(jt.libm_used for jt in joints))), *trig]
    members = []
    for f in joints_state_layout(design):
        ctype = f"{design.name}_real" if f.ctype == "real" else f.ctype
        members.append((f"{ctype} {f.name}{'' if f.length is None else f'[{_size(design, f.length)}]'};", f.doc))
    width = max(len(d) for d, _ in members)
    return {
        "state_lines": [f"{d.ljust(width)} /* {doc} */" for d, doc in members],
        "gated": gated(design),
        "law_after_observe": scheme.law_after_observe,
        "tune": joints_tunable_c(design),
        "name": design.name,
        "upper": design.name.upper(),
        "J": design.J,
        "n": design.n,
        "nx": offset,
        "ctype": sc.ctype,
        "scheme": first.codegen.scheme,
        "scheme_title": scheme.title,
        "spec_sha256": spec.source_sha256 or "none (spec not read from a file)",
        "banner_mark": BANNER_MARK,
        "ts": sc.literal(first.ts, "sampling.period"),
        "ts_exact": ff(first.ts),
        "joints": joints,
        "inertia": inertia,
        "finite_test": _finite_test(design),
        "zero": f"({design.name}_real)0",
        "cost_note": f"{pows} pow call{'s' if pows != 1 else ''} per step"
        + (f" ({scheme.title} evaluates each observer {scheme.evaluations} times)" if scheme.evaluations > 1 else ""),
        "math_functions": ", ".join(libm),
        "math_lines": math_lines,
        "kind": "linear GPIO observers + GPI laws (eq. 21)" if design.is_linear else "finite-time FTSO (eq. 11) + FTOF laws (eq. 12)",
    }


ARTIFACTS = (
    ("joints.h.jinja", "{name}.h"),
    ("joints.c.jinja", "{name}.c"),
    ("joints_example.c.jinja", "example_main.c"),
    ("makefile.mk.jinja", "Makefile"),
    ("cmakelists.txt.jinja", "CMakeLists.txt"),
)

#: the c99 target's form for J joints (``rftc.designer.targets.get_joint_target``)
JOINT_TARGETS = (JointTarget("c99", "c99", ARTIFACTS, render_context),)
