"""Exact Routh–Hurwitz test with a printable certificate (the Routh first column)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.numbers import MAX_EXACT_DIGITS, printable


@dataclass(frozen=True)
class Certificate:
    """Outcome of the Routh test on s^N + a_1 s^(N-1) + ... + a_N.

    ``first_column`` has N+1 entries when the array completes; a polynomial is Hurwitz
    exactly when all of them are positive. A zero in the first column stops the array
    (the polynomial has roots on or to the right of the imaginary axis, or symmetric
    about the origin): it is declared not Hurwitz and the column is cut after the zero.
    """

    hurwitz: bool
    first_column: tuple[Fraction, ...]
    reason: str


def routh(coeffs: tuple[Fraction, ...], field: str = "polynomial") -> Certificate:
    """Routh array of the monic polynomial with lower coefficients ``coeffs`` (exact).

    Entries can grow quickly with long inputs; a row holding a number beyond the bound
    of what rftc prints (MAX_EXACT_DIGITS) stops the array with a SpecError on ``field``
    before the next, costlier row is formed.
    """
    full = [Fraction(1), *coeffs]
    rows = [full[0::2], full[1::2]]
    width = len(rows[0])
    rows = [r + [Fraction(0)] * (width - len(r)) for r in rows]
    column = [rows[0][0]]
    for _ in range(len(coeffs)):
        upper, lower = rows[-2], rows[-1]
        pivot = lower[0]
        column.append(pivot)
        if pivot == 0:
            return Certificate(False, tuple(column), f"zero in the first column at row {len(column) - 1}")
        nxt = [(pivot * upper[j + 1] - upper[0] * lower[j + 1]) / pivot for j in range(width - 1)]
        if not all(printable(v) for v in nxt):
            raise SpecError(field, f"gives a Routh array entry (row {len(rows)}) whose exact value needs more than {MAX_EXACT_DIGITS} digits; use fewer digits")
        rows.append(nxt + [Fraction(0)])
    changes = sum(1 for a, b in zip(column, column[1:]) if (a > 0) != (b > 0))
    if changes == 0:
        return Certificate(True, tuple(column), "all first-column entries positive")
    return Certificate(False, tuple(column), f"{changes} sign change(s): {changes} root(s) in the right half-plane")
