"""The C of ``codegen.tunable`` for J joints (a helper of c99_joints, no TARGET): every
joint's gains in the state, recomputed by ``NAME_set_j<j>_<section>_<parameter>``.

``codegen.tunable`` is shared, so each joint has the same parameters, each its own value
(from its own poles, ``[joint.<j>.observer]`` included). The formulas and their rounding
are the single joint's (``rftc.designer.targets.c99.tune.sections``): a set function
gives the gains a regeneration at the new value would print, to the same K + 1/2 ulp.

State (after the fixed members): ``ell[NX]`` (joint j's ℓ at its x̂ offset), ``c[J*N]``
(joint j's c at j·N) and ``param[NP]`` (joint j's parameters at j·NP_JOINT, in the order
``codegen.tunable`` lists them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rftc.designer.joints import JointsDesign
from rftc.designer.targets import StateField
from rftc.designer.targets.c99.printer import SCALARS
from rftc.designer.targets.c99.tune import Section, gain_function, sections
from rftc.designer.tunable import OK, OUTSIDE, UNREPRESENTABLE, c_name, check_tunable

#: the members a tunable multi-joint build appends
TUNABLE_STATE = (
    StateField("ell", "real", "NX", "every joint's l_1..l_N in use, one block per joint (as xhat)"),
    StateField("c", "real", "JN", "every joint's c_1..c_n in use: joint j's at j*N"),
    StateField("param", "real", "NP", "every joint's tunable parameters: joint j's at j*NP_JOINT"),
)


@dataclass(frozen=True)
class JointsTunableC:
    """What ``codegen.tunable`` adds to ``templates/c99/joints.*.jinja``; empty when off."""

    on: bool = False
    defines: list[str] = field(default_factory=list)
    declarations: list[str] = field(default_factory=list)
    init_lines: list[str] = field(default_factory=list)
    functions: list[str] = field(default_factory=list)


def setter_name(name: str, j: int, parameter: str) -> str:
    """``arm``, 1, ``observer.bandwidth`` -> ``arm_set_j1_observer_bandwidth``."""
    return f"{name}_set_j{j}_{c_name(parameter)}"


def _gain_function(design: JointsDesign, j: int, sec: Section) -> list[str]:
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"
    size = f"{name.upper()}_J{j}_NX_" if sec.which == "observer" else f"{upper}_N"
    symbol = "l" if sec.which == "observer" else "c"
    signature = f"static void {name}_j{j}_{sec.which}_gains_(const {real} p[{upper}_NP_JOINT], {real} g[{size}])"
    return gain_function(sec, real, symbol, f"Joint {j}: ", signature)


def _set_function(design: JointsDesign, j: int, offset: int, sec: Section, index: int, parameter: str, sym: str) -> list[str]:
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"
    if sec.which == "observer":
        member, size, at = "ell", f"{upper}_J{j}_NX_", offset
    else:
        member, size, at = "c", f"{upper}_N", j * design.n
    base = f"{j} * {upper}_NP_JOINT"
    return [
        f"int {setter_name(name, j, parameter)}({name}_state *s, {real} value)",
        "{",
        f"    {real} p[{upper}_NP_JOINT], g[{size}];",
        "    int j;",
        f"    if (!(value > 0) || !isfinite(value)) return {upper}_SET_OUTSIDE; /* the certified set: {sym} > 0, finite */",
        f"    for (j = 0; j < {upper}_NP_JOINT; ++j) p[j] = s->param[{base} + j];",
        f"    p[{index}] = value;",
        f"    {name}_j{j}_{sec.which}_gains_(p, g);",
        f"    for (j = 0; j < {size}; ++j) {{",
        f"        if (!isnormal(g[j])) return {upper}_SET_UNREPRESENTABLE; /* overflow or underflow in {real} */",
        "    }",
        f"    for (j = 0; j < {size}; ++j) s->{member}[{at} + j] = g[j];",
        f"    s->param[{base} + {index}] = value;",
        f"    return {upper}_SET_OK;",
        "}",
    ]


def joints_tunable_c(design: JointsDesign) -> JointsTunableC:
    """The template pieces of ``codegen.tunable`` for J joints (off when it is empty)."""
    first = design.joints[0].spec
    tunable = first.codegen.tunable
    if not tunable:
        return JointsTunableC()
    name, upper, real = design.name, design.name.upper(), f"{design.name}_real"
    sc = SCALARS[first.codegen.scalar]

    def literal(value: object, what: str = "a constant") -> str:
        # cast like every constant: an overriding NAME_REAL then meets no bare literal
        return f"({real}){sc.literal(value, what)}"  # type: ignore[arg-type]

    big_p = len(tunable)
    defines = [
        f"#define {upper}_NP_JOINT {big_p} /* tunable parameters of each joint: {', '.join(tunable)} */",
        f"#define {upper}_NP ({design.J} * {upper}_NP_JOINT)",
        f"#define {upper}_SET_OK {OK}",
        f"#define {upper}_SET_OUTSIDE {OUTSIDE} /* not finite and > 0: outside the certified set; gains kept */",
        f"#define {upper}_SET_UNREPRESENTABLE {UNREPRESENTABLE} /* a gain overflows or underflows {real}; gains kept */",
    ]
    declarations = [
        f"/* Run-time tuning (codegen.tunable), joint by joint: {name}_set_j<j>_<parameter> recomputes",
        " * joint j's family of gains from the formulas in its bandwidth parameters and stores them",
        f" * in s; init sets the spec's. Returns {upper}_SET_OK, or {upper}_SET_OUTSIDE /",
        f" * {upper}_SET_UNREPRESENTABLE and changes nothing. The Routh certificate holds for every",
        " * positive value (rftc design); the sampled loop at the new value is as verified as a",
        " * regeneration at it would be: not by this call. */",
    ]
    init: list[str] = []
    functions: list[str] = []
    offset = 0
    for j, d in enumerate(design.joints):
        spec = d.spec
        check_tunable(list(spec.codegen.tunable), spec.controller.poles, spec.observer.poles, spec.codegen.scheme)
        tag = f"{upper}_J{j}"
        declarations += [f"int {setter_name(name, j, p)}({name}_state *s, {real} value);" for p in tunable]
        init += [f"s->ell[{offset + k}] = {tag}_L{k + 1}_;" for k in range(d.N)]
        init += [f"s->c[{j * design.n + i}] = {tag}_C{i + 1}_;" for i in range(d.n)]
        chars = {"observer": spec.observer.poles, "controller": spec.controller.poles}
        for i, p in enumerate(tunable):
            section, key = p.split(".")
            init.append(f"s->param[{j * big_p + i}] = {literal(getattr(chars[section], key), f'joint[{j}].{p}')}; /* joint {j}: {p} */")
        for sec in sections(d, literal):
            functions += ["", *_gain_function(design, j, sec)]
            for index, parameter, sym in sec.parameters:
                functions += ["", *_set_function(design, j, offset, sec, index, parameter, sym)]
        offset += d.N
    return JointsTunableC(True, defines, declarations, init, functions)
