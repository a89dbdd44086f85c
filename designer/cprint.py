"""Printing exact numbers as C literals, per scalar type.

double: 17 significant digits (enough to round-trip every double), no suffix.
float:  9 significant digits of the nearest float (enough to round-trip every float),
        suffix ``f``. Both always carry a decimal point or an exponent, so no literal is
        read as an integer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.errors import SpecError


@dataclass(frozen=True)
class Scalar:
    """The C spelling of one scalar type: its name, literal suffix and libm functions."""

    ctype: str
    suffix: str
    digits: int
    pow: str
    fabs: str
    copysign: str

    def literal(self, value: Fraction | int | float, what: str = "a constant") -> str:
        """The C literal of ``value``; SpecError when the type cannot hold it."""
        try:
            x = float(value)
            if self.ctype == "float":
                with np.errstate(over="raise", under="ignore"):
                    x = float(np.float32(x))
        except (OverflowError, FloatingPointError):
            x = math.inf
        if not math.isfinite(x) or (x == 0 and value != 0):
            raise SpecError("codegen.scalar", f"{self.ctype} cannot hold {what} (overflows or underflows to 0)", f"{float(value):.6g}")
        text = format(x, f".{self.digits}g")
        if not any(ch in text for ch in ".e"):
            text += ".0"
        return text + self.suffix


SCALARS = {
    "double": Scalar("double", "", 17, "pow", "fabs", "copysign"),
    "float": Scalar("float", "f", 9, "powf", "fabsf", "copysignf"),
}
