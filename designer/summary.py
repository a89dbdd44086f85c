"""The human-readable summary that ``rftc design`` prints."""

from __future__ import annotations

from fractions import Fraction

from rftc.designer.design import Design
from rftc.designer.hurwitz import Certificate
from rftc.designer.numbers import format_fraction as ff


def _row(label: str, values: tuple[Fraction, ...], sub: str, start: int = 1) -> str:
    cells = ", ".join(f"{sub}_{i} = {ff(v)}" for i, v in enumerate(values, start))
    return f"  {label:<9}{cells}"


def _cert(label: str, cert: Certificate, confirmed: bool | None) -> list[str]:
    verdict = "Hurwitz" if cert.hurwitz else "NOT Hurwitz"
    column = ", ".join(ff(v) for v in cert.first_column)
    lines = [f"  {label:<11}{verdict} ({cert.reason})", f"  {'':<11}Routh first column: [{column}]"]
    if confirmed is not None:
        lines.append(f"  {'':<11}stated poles are {'exactly' if confirmed else 'NOT'} the roots")
    return lines


def _symbolic_lines(design: Design) -> list[str]:
    """Which path made each polynomial; formulas and family certificates for bandwidth forms."""
    chars = {"controller": design.spec.controller.poles, "observer": design.spec.observer.poles}
    entries = dict.fromkeys(chars)
    if any(char.form == "bandwidth" for char in chars.values()):
        from rftc.designer import symbolic  # sympy loads only for designs that need it

        entries = symbolic.with_printed(chars["controller"], chars["observer"])
    lines = []
    for which, char in chars.items():
        lines.append(f"{which + ':':<12}{char.path} path")
        entry = entries[which]
        if entry is not None:
            from rftc.designer import symbolic

            lines += symbolic.summary_lines(*entry)
    return lines


def format_summary(design: Design) -> str:
    spec = design.spec
    kind = "linear GPIO/GPI (eq. 21)" if design.is_linear else "finite-time FTSO + FTOF (eqs. 11, 12)"
    lines = [
        f"design {design.name}: n = {design.n}, m = {design.m}, N = {design.N}, {kind}",
        f"  input gain psi0 = {ff(spec.psi0)} (= {float(spec.psi0):.6g}), sample period Ts = {ff(spec.ts)} s",
        "controller  p_c(s) = s^n + c_n s^(n-1) + ... + c_1",
        _row("gains", design.c, "c"),
        _row("powers", design.rho, "rho"),
        f"observer    p_o(s) = s^N + l_1 s^(N-1) + ... + l_N, iota = {ff(spec.observer.iota)}",
        _row("gains", design.ell, "l"),
        _row("powers", design.varrho, "eq"),
        "certificates (exact Routh-Hurwitz)",
        *_cert("p_c:", design.hurwitz_controller, design.roots_confirmed_controller),
        *_cert("p_o:", design.hurwitz_observer, design.roots_confirmed_observer),
        f"conditions  {sum(c.holds for c in design.conditions)}/{len(design.conditions)} of the paper's rules hold",
        *_symbolic_lines(design),
    ]
    if spec.codegen.tunable:
        setters = ", ".join(f"{design.name}_set_{p.replace('.', '_')}" for p in spec.codegen.tunable)
        lines.append(f"run-time    codegen.tunable: {', '.join(spec.codegen.tunable)} ({setters}: values > 0, the certified set)")
    if design.warnings:
        lines.append("warnings")
        lines += [f"  - {w}" for w in design.warnings]
    lines.append("result: " + ("certified" if design.certified else "NOT certified: see the certificates above"))
    return "\n".join(lines)
