"""The one printed formula of the paper that derivation itself needs.

``derive`` warns, at design time and without loading verification, that the paper's l_0
is a misprint (DESIGN.md §2); for that it needs the formula exactly as printed. Every
other fact of the paper (its printed values, bands, f values, experiment 3's amplitude,
errata) is in ``verification/paper_facts.py``, which uses this one too.
"""

from __future__ import annotations

from fractions import Fraction


def printed_observer_gains(kappa: Fraction, zeta: Fraction, omega: Fraction) -> tuple[Fraction, ...]:
    """[l_0, …, l_4] exactly as Section IV-B prints them for (s+κ_o)(s²+2ζ_oω_o s+ω_o²)²."""
    k, z, w = kappa, zeta, omega
    return (
        k + 5 * z * w,
        2 * w**2 + 4 * z**2 * w**2 + 4 * z * w * k,
        4 * z * w**3 + 2 * w**2 * k + 4 * z**2 * w**2 * k,
        4 * z * w**3 * k + w**4,
        w**4 * k,
    )
