"""The fractional powers: Bhat–Bernstein ρ_1..ρ_n (corrected eq. 7) and observer k·ι+1.

Conditions are returned as :class:`Condition` records so a Design can show every rule it
was checked against; :func:`require` turns the first failing one into a SpecError.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction as ff


@dataclass(frozen=True)
class Condition:
    """One rule of the paper, the field it constrains, and whether the design meets it."""

    field: str
    rule: str
    value: str
    holds: bool
    valid: str = ""  # a value that meets the rule, which the error names ("e.g. -2/11")


def require(conditions: list[Condition]) -> None:
    for cond in conditions:
        if not cond.holds:
            raise SpecError(cond.field, f"{cond.rule} (e.g. {cond.valid})" if cond.valid else cond.rule, cond.value)


def rho_conditions(rho: Fraction, field: str = "controller.rho") -> list[Condition]:
    """ρ ∈ (0, 1]; ρ = 1 is the linear GPI law."""
    return [Condition(field, "must lie in (0, 1] (1 is the linear GPI law)", ff(rho), 0 < rho <= 1, "9/10")]


def controller_powers(rho: Fraction, n: int) -> tuple[Fraction, ...]:
    """ρ_1..ρ_n from ρ_n = ρ, ρ_{n+1} = 1 and ρ_{i-1} = ρ_i ρ_{i+1} / (2ρ_{i+1} − ρ_i).

    The paper prints the left side as ρ_{n−1}; Bhat & Bernstein (2005) recurse on ρ_{i−1}.
    """
    rhos = {n + 1: Fraction(1), n: rho}
    for i in range(n, 1, -1):
        denominator = 2 * rhos[i + 1] - rhos[i]
        if denominator <= 0:  # cannot happen for ρ in (0, 1]; kept as a guard on the recursion
            raise SpecError("controller.rho", f"recursion needs 2ρ_{i + 1} − ρ_{i} > 0", ff(denominator))
        rhos[i - 1] = rhos[i] * rhos[i + 1] / denominator
    return tuple(rhos[i] for i in range(1, n + 1))


def recursion_conditions(rhos: tuple[Fraction, ...]) -> list[Condition]:
    """2ρ_{i+1} − ρ_i > 0 along the recursion (ρ_{n+1} = 1), and each ρ_i in (0, 1]."""
    chain = (*rhos, Fraction(1))
    out = []
    for i in range(len(rhos)):
        margin = 2 * chain[i + 1] - chain[i]
        out.append(Condition("controller.rho", f"2ρ_{i + 2} − ρ_{i + 1} > 0", ff(margin), margin > 0))
        out.append(Condition("controller.rho", f"ρ_{i + 1} in (0, 1]", ff(chain[i]), 0 < chain[i] <= 1))
    return out


def valid_iota(N: int) -> Fraction:
    """A finite-time ι that every rule admits for N = n + m observer equations: −2/(2N+1)
    (p = 2 even, q = 2N+1 odd, and −2/(2N+1) > −1/N); the paper's −2/9 for N = 4."""
    return Fraction(-2, 2 * N + 1)


def iota_conditions(iota: Fraction, N: int, relax_parity: bool, field: str = "observer.iota") -> list[Condition]:
    """ι = −p/q ∈ (−1/N, 0] with p even and q odd after reduction (0 is the linear GPIO).

    The parity rule comes from Lemma 1, where z^(ι+1) must be real for negative z; with
    sig(z)^a = sign(z)|z|^a (Definition 1) any rational ι works, so it may be relaxed.
    """
    bound = Fraction(-1, N)
    example = ff(valid_iota(N))
    out = [Condition(field, f"must lie in ({ff(bound)}, 0] (0 is the linear GPIO)", ff(iota), bound < iota <= 0, example)]
    if iota != 0 and not relax_parity:
        p, q = -iota.numerator, iota.denominator
        parity_ok = p % 2 == 0 and q % 2 == 1
        out.append(
            Condition(
                field,
                "must be -p/q with p even and q odd after reduction (set observer.relax_parity = true to waive)",
                ff(iota),
                parity_ok,
                example,
            )
        )
    return out


def observer_powers(iota: Fraction, N: int) -> tuple[Fraction, ...]:
    """Power of observer equation k = 1..N (x̂_0 is k = 1): k·ι + 1."""
    return tuple(k * iota + 1 for k in range(1, N + 1))
