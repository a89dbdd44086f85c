"""Printing exact numbers as C literals, per scalar type.

double: 17 significant digits (enough to round-trip every double), no suffix.
float:  9 significant digits of the nearest float (enough to round-trip every float),
        suffix ``f``. Both always carry a decimal point or an exponent, so no literal is
        read as an integer.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np


@dataclass(frozen=True)
class Scalar:
    """The C spelling of one scalar type: its name, literal suffix and libm functions."""

    ctype: str
    suffix: str
    digits: int
    pow: str
    fabs: str
    copysign: str

    def literal(self, value: Fraction | int | float) -> str:
        x = float(value)
        if self.ctype == "float":
            x = float(np.float32(x))
        text = format(x, f".{self.digits}g")
        if not any(ch in text for ch in ".en"):
            text += ".0"
        return text + self.suffix


SCALARS = {
    "double": Scalar("double", "", 17, "pow", "fabs", "copysign"),
    "float": Scalar("float", "f", 9, "powf", "fabsf", "copysignf"),
}
