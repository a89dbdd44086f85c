"""The paper's printed gain formulas: the one paper fact the design stage itself needs.

``rftc design`` compares the paper's Section IV-B formulas with the symbolic expansion
(``designer/symbolic.py``) and flags the l_0 misprint without loading verification, so
the formulas as printed live here. Every other fact of the paper (its printed values
beside the derived ones, bands, f values, experiment 3's amplitude, the band window,
errata) is in ``verification/paper_facts.py``, which uses these formulas too.
"""

from __future__ import annotations

from typing import Any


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
