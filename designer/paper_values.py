"""The numbers the paper prints for its own design, next to what rftc derives.

Only meaningful when the spec has the paper's shape (n = 2, m = 3, the bandwidth forms of
Section IV-B); each row names the paper's symbol and says whether the printed value is
a misprint (DESIGN.md §2).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from rftc.designer.numbers import format_fraction as ff

if TYPE_CHECKING:
    from rftc.designer.design import Design


@dataclass(frozen=True)
class PrintedValue:
    symbol: str  # the paper's name
    printed: str
    derived: str
    agrees: bool
    note: str


def printed_observer_gains(kappa: Any, zeta: Any, omega: Any) -> tuple[Any, ...]:
    """[l_0, …, l_4] exactly as Section IV-B prints them for (s+κ_o)(s²+2ζ_oω_o s+ω_o²)²."""
    k, z, w = kappa, zeta, omega
    return (
        k + 5 * z * w,
        2 * w**2 + 4 * z**2 * w**2 + 4 * z * w * k,
        4 * z * w**3 + 2 * w**2 * k + 4 * z**2 * w**2 * k,
        4 * z * w**3 * k + w**4,
        w**4 * k,
    )


def printed_formulas(which: str, degree: int, symbols: tuple[Any, ...]) -> dict[str, Any]:
    """Section IV-B's printed gain formulas, keyed by the paper's symbol, in rftc's gain order,
    as expressions in ``symbols`` (ω, ζ[, κ]); empty where the paper prints none for the shape."""
    if which == "observer" and degree == 5 and len(symbols) == 3:
        omega, zeta, kappa = symbols
        return {f"l_{i}": g for i, g in enumerate(printed_observer_gains(kappa, zeta, omega))}
    if which == "controller" and degree == 2:
        omega, zeta = symbols[:2]
        return {"c_0": omega**2, "c_1": 2 * zeta * omega}
    return {}


def is_paper_shape(design: Design) -> bool:
    obs, ctrl = design.spec.observer.poles, design.spec.controller.poles
    return (design.n, design.m) == (2, 3) and obs.form == "bandwidth" and ctrl.form == "bandwidth"


def printed_values(design: Design) -> list[PrintedValue]:
    """The paper's Section IV-B values next to rftc's; empty unless this is the paper's design
    (for other parameters the paper prints nothing to compare with)."""
    if not is_paper_design(design):
        return []
    obs, ctrl = design.spec.observer.poles, design.spec.controller.poles
    zc, wc = ctrl.damping, ctrl.bandwidth
    assert obs.kappa is not None and obs.damping is not None and obs.bandwidth is not None
    assert zc is not None and wc is not None
    printed_l = printed_observer_gains(obs.kappa, obs.damping, obs.bandwidth)
    rows = []
    for i, (p, d) in enumerate(zip(printed_l, design.ell)):
        note = "misprint: the expansion gives κ_o + 4ζ_oω_o" if i == 0 and p != d else "as printed"
        rows.append(PrintedValue(f"l_{i} (rftc ℓ_{i + 1})", ff(p), ff(d), p == d, note))
    for i, (p, d) in enumerate(zip((wc**2, 2 * zc * wc), design.c)):
        rows.append(PrintedValue(f"c_{i} (rftc c_{i + 1})", ff(p), ff(d), p == d, "as printed"))
    rows.append(
        PrintedValue(
            "ρ_1", "7/13", ff(design.rho[0]), design.rho[0] == Fraction(7, 13), "agrees with the corrected eq. (7) (the paper prints ρ_{n−1} for ρ_{i−1})"
        )
    )
    return rows


#: Experiment 1 on the paper's hardware (Figs. 3-4, 5°, 1 Hz), steady-state error bands in degrees.
PAPER_EXP1_BANDS = {"RFTC": (-0.0326, 0.0328), "GPIC": (-0.3812, 0.2605)}
#: Experiment 3: the paper reports accurate tracking for f over this range.
PAPER_EXP3_RANGE = (Fraction(85, 100), Fraction(5))
PAPER_REFERENCE = (Fraction(5), Fraction(1))  # amplitude in degrees, frequency in Hz


def is_paper_design(design: Design) -> bool:
    """The paper's own numbers: its shape and its parameters (Section IV-B)."""
    if not is_paper_shape(design):
        return False
    obs, ctrl = design.spec.observer.poles, design.spec.controller.poles
    return (
        (obs.kappa, obs.damping, obs.bandwidth) == (Fraction(120), Fraction(1), Fraction(120))
        and (ctrl.damping, ctrl.bandwidth) == (Fraction(1), Fraction(60))
        and design.spec.controller.rho == Fraction(7, 10)
        and design.spec.observer.iota == Fraction(-2, 15)
        and design.spec.psi0 == 1 / Fraction("4.15e-6")
        and design.spec.ts == Fraction(1, 10000)
    )


ERRATA = (
    "eq. (7) prints ρ_{n−1} = ρ_iρ_{i+1}/(2ρ_{i+1} − ρ_i); the recursion (Bhat & Bernstein 2005) is on ρ_{i−1}.",
    "Lemma 1 prints the same power ι+1 in every observer equation; eq. (11) with its list of ϱ is the form implemented (equation k has power k·ι+1).",
    "eq. (15) mixes c_i and c_{i+1}; eq. (12) is the law implemented.",
    "eq. (20) names the observer powers ρ_1, ρ_2, ρ_{2+j+1}: they are the observer's k·ι+1, not the controller's ρ_1, ρ_2.",
    "Section IV-B prints l_0 = κ_o + 5ζ_oω_o for (s+κ_o)(s²+2ζ_oω_o s+ω_o²)²; the expansion gives κ_o + 4ζ_oω_o.",
)
