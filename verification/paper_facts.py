"""The paper's facts, in one place: what it prints, what it measured, how it ran its rig.

Only meaningful when the spec has the paper's shape (n = 2, m = 3, the bandwidth forms of
Section IV-B) and runs on the paper's rig kind; each printed value names the paper's
symbol and says whether it is a misprint (DESIGN.md §2). The printed observer gains stay
in ``designer/paper_values.py`` because ``derive`` warns about l_0 without verification.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.design import Design
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.paper_values import printed_observer_gains

#: The paper's experiments run on a single-link manipulator: the rig kind they compare with.
PAPER_KIND = "manipulator"
#: Experiment 1 on the paper's hardware (Figs. 3-4, 5°, 1 Hz), steady-state error bands in degrees.
PAPER_EXP1_BANDS = {"RFTC": (-0.0326, 0.0328), "GPIC": (-0.3812, 0.2605)}
#: Experiment 3: the paper reports accurate tracking for f over this range.
PAPER_EXP3_RANGE = (Fraction(85, 100), Fraction(5))
#: Experiment 3's gain factors f (μ̂ = f·μ), the paper's Fig. 7.
F_VALUES = (Fraction(85, 100), Fraction(9, 10), Fraction(1), Fraction(5))
#: Experiment 3's reference amplitude, degrees (experiments 1 and 2 take theirs from the rig).
EXP3_AMPLITUDE_DEG = Fraction(8)
PAPER_REFERENCE = (Fraction(5), Fraction(1))  # experiments 1 and 2: amplitude in degrees, frequency in Hz
#: The paper's steady-state window is t ∈ [2, 6] s; its start, s.
BAND_START = Fraction(2)

ERRATA = (
    "eq. (7) prints ρ_{n−1} = ρ_iρ_{i+1}/(2ρ_{i+1} − ρ_i); the recursion (Bhat & Bernstein 2005) is on ρ_{i−1}.",
    "Lemma 1 prints the same power ι+1 in every observer equation; eq. (11) with its list of ϱ is the form implemented (equation k has power k·ι+1).",
    "eq. (15) mixes c_i and c_{i+1}; eq. (12) is the law implemented.",
    "eq. (20) names the observer powers ρ_1, ρ_2, ρ_{2+j+1}: they are the observer's k·ι+1, not the controller's ρ_1, ρ_2.",
    "Section IV-B prints l_0 = κ_o + 5ζ_oω_o for (s+κ_o)(s²+2ζ_oω_o s+ω_o²)²; the expansion gives κ_o + 4ζ_oω_o.",
)


@dataclass(frozen=True)
class PrintedValue:
    symbol: str  # the paper's name
    printed: str
    derived: str
    agrees: bool
    note: str


def is_paper_shape(design: Design) -> bool:
    obs, ctrl = design.spec.observer.poles, design.spec.controller.poles
    return (design.n, design.m) == (2, 3) and obs.form == "bandwidth" and ctrl.form == "bandwidth"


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
