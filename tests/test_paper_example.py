"""The paper's design (Section IV-B), with the expected numbers derived by hand.

All five observer poles sit at -120 (κ_o = ω_o = 120, ζ_o = 1), so p_o = (s+120)^5 and
ℓ_k = C(5, k)·120^k by the binomial theorem; p_c = (s+60)^2 gives c = (60², 2·60).
ρ_1 = ρ·1/(2·1 − ρ) = (7/10)/(13/10) = 7/13 by the corrected eq. (7); the observer powers
are 1 + k·(−2/15) = 13/15, 11/15, 9/15, 7/15, 5/15 as the paper lists them.
"""

from __future__ import annotations

from fractions import Fraction as F
from math import comb

from rftc import derive, load_spec


def test_paper_numbers(example_path):
    design = derive(load_spec(example_path))
    assert design.rho == (F(7, 13), F(7, 10))
    assert design.varrho == (F(13, 15), F(11, 15), F(9, 15), F(7, 15), F(5, 15))
    assert design.ell == tuple(F(comb(5, k) * 120**k) for k in range(1, 6))
    assert design.ell == (600, 144000, 17280000, 1036800000, 24883200000)
    assert design.c == (3600, 120)
    assert design.hurwitz_controller.hurwitz and design.hurwitz_observer.hurwitz
    assert design.certified and not design.is_linear
    assert design.spec.psi0 == 1 / F("4.15e-6")


def test_paper_misprint_is_flagged_not_copied(example_path):
    design = derive(load_spec(example_path))
    kappa, zeta, omega = 120, 1, 120
    assert design.ell[0] == kappa + 4 * zeta * omega  # not the printed κ_o + 5ζ_oω_o = 720
    assert any("(1−δ, 1)" in w for w in design.warnings)
    # the symbolic comparison finds the misprint: printed − expanded = (5 − 4)·ζ_o·ω_o
    from rftc.designer.symbolic import with_printed

    fam, printed = with_printed(design.spec.controller.poles, design.spec.observer.poles)["observer"]
    flagged = [p for p in printed if not p.agrees]
    assert [p.symbol for p in flagged] == ["l_0"]
    w_o, z_o = fam.symbols[:2]
    assert flagged[0].difference == w_o * z_o


def test_paper_printed_formulas_for_the_other_gains(example_path):
    """l_1..l_4 as printed in the paper are right; check them against the derivation."""
    design = derive(load_spec(example_path))
    k, z, w = F(120), F(1), F(120)
    printed = (
        2 * w**2 + 4 * z**2 * w**2 + 4 * z * w * k,
        4 * z * w**3 + 2 * w**2 * k + 4 * z**2 * w**2 * k,
        4 * z * w**3 * k + w**4,
        w**4 * k,
    )
    assert design.ell[1:] == printed


def test_baseline_is_one_call_away(example_path):
    design = derive(load_spec(example_path))
    base = design.baseline()
    assert base.is_linear and base.name == "paper_gpic"
    assert base.rho == (1, 1) and set(base.varrho) == {1}
    assert base.ell == design.ell and base.c == design.c
    assert not any("(1−δ, 1)" in w for w in base.warnings)
