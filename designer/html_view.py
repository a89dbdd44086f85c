"""A design as HTML for Jupyter (``Design._repr_html_``): its gains and powers, exact, the
formulas of a bandwidth form in the bandwidths (sympy's MathML), and the certificates."""

from __future__ import annotations

from html import escape
from typing import TYPE_CHECKING

from rftc.designer.numbers import format_fraction as ff

if TYPE_CHECKING:
    from rftc.designer.design import Design


def _table(headers: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _formulas(design: Design) -> dict[str, list[str]]:
    """Each bandwidth-form family's gain formulas as MathML, by family (controller, observer)."""
    chars = {"controller": design.spec.controller.poles, "observer": design.spec.observer.poles}
    if not any(char.form == "bandwidth" for char in chars.values()):
        return {}
    import sympy

    from rftc.designer import symbolic

    out: dict[str, list[str]] = {}
    for which, entry in symbolic.with_printed(chars["controller"], chars["observer"]).items():
        if entry is not None:
            fam = entry[0]
            out[which] = [sympy.mathml(e, printer="presentation") for e in fam.gains]
    return out


def design_html(design: Design) -> str:
    """The HTML Jupyter shows for ``design``."""
    kind = "linear GPIO/GPI (eq. 21)" if design.is_linear else "finite-time FTSO + FTOF (eqs. 11, 12)"
    formulas = _formulas(design)
    ctrl = formulas.get("controller", [])
    obs = formulas.get("observer", [])

    def formula(which: list[str], i: int) -> str:
        return f"<math>{which[i]}</math>" if i < len(which) else ""

    parts = [
        f"<p><b>{escape(design.name)}</b>: n = {design.n}, m = {design.m}, N = {design.N}, {escape(kind)}; "
        f"ψ0 = {escape(ff(design.spec.psi0))}, Ts = {escape(ff(design.spec.ts))} s, ι = {escape(ff(design.spec.observer.iota))}; "
        f"{'certified Hurwitz' if design.certified else '<b>NOT certified</b>'}</p>",
        _table(
            ["gain", "exact", "formula", "power", "exact"],
            [
                [f"c<sub>{i}</sub>", escape(ff(c)), formula(ctrl, i - 1), f"ρ<sub>{i}</sub>", escape(ff(r))]
                for i, (c, r) in enumerate(zip(design.c, design.rho), 1)
            ],
        ),
        _table(
            ["gain", "exact", "formula", "power of equation k", "exact"],
            [[f"ℓ<sub>{k}</sub>", escape(ff(g)), formula(obs, k - 1), f"k = {k}", escape(ff(p))] for k, (g, p) in enumerate(zip(design.ell, design.varrho), 1)],
        ),
    ]
    parts += [f"<p>⚠ {escape(w)}</p>" for w in design.warnings]
    return "\n".join(parts)
