"""The report's section on the symbolic path: gain formulas as typeset mathematics, the
certificate for the whole family, and the paper's printed formulas beside the expansion."""

from __future__ import annotations

import sympy
from sympy.printing.mathml import mathml

from rftc.designer import symbolic
from rftc.designer.design import Design
from rftc.reporting.document import Section, verdict


def _equation(section: Section, label: str, expr: sympy.Expr) -> None:
    eq = sympy.Eq(sympy.Symbol(label), expr, evaluate=False)
    section.math(sympy.latex(eq), mathml(eq, printer="presentation"))


def symbolic_section(design: Design) -> Section:
    """Which path made each polynomial, and for bandwidth forms the formulas and proofs."""
    sec = Section("Gains as formulas (symbolic path)", "symbolic")
    for which, entry in symbolic.with_printed(design.spec.controller.poles, design.spec.observer.poles).items():
        if entry is None:
            sec.para(f"The {which} polynomial is stated by poles or gains: its gains come from the numeric path (exact rationals, no formulas).")
            continue
        fam, printed = entry
        values = ", ".join(f"{symbolic.display(s)} = {v}" for s, v in fam.values.items())
        sec.para(f"The {which} polynomial is stated in bandwidth form ({values}): sympy expands it, and the gains are these formulas.")
        for k, gain in enumerate(fam.gains, 1):
            _equation(sec, f"{fam.gain_symbol}_{k}", gain)
        if fam.certified_for_all:
            sec.para(
                f"Certified Hurwitz for {fam.admissible_set}: the fraction-free Routh first column f_0..f_{fam.degree} "
                "(r_k = f_k / f_(k−1)) consists of polynomials with positive coefficients only, so every entry is positive "
                "for every positive value of the parameters, not only at the spec's."
            )
        else:
            sec.note("The positive-coefficient test does not prove every Routh entry; the exact conditions are checked at the spec's values.")
            sec.table(["condition", "at the spec's values"], [[text, verdict(holds, "holds", "FAILS")] for text, holds in fam.conditions()])
        if printed:
            sec.table(
                ["paper", "printed", "expansion", "printed − expansion", "agrees"],
                [
                    [p.symbol, symbolic.display(p.printed), symbolic.display(p.derived), symbolic.display(p.difference), verdict(p.agrees, "yes", "NO")]
                    for p in printed
                ],
                f"The paper's printed {which} formulas (Section IV-B) against the expansion",
            )
    return sec
