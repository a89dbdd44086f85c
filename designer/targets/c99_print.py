"""C99 spelling of a design: literals per scalar type, eqs. (11)/(12) and the scheme's update.

Literals. double: 17 significant digits (enough to round-trip every double), no suffix.
float: 9 significant digits of the nearest float (enough to round-trip every float),
suffix ``f``. Both always carry a decimal point or an exponent, so no literal is read as
an integer.

Cost: all N observer powers act on the same |e|, so sig(e)^(kι+1) = e·t^k with
t = |e|^ι is built by repeated multiplication from e (each partial product is
|e|^(kι+1) ≤ max(1, |e|), so nothing overflows); one ``pow`` per observer evaluation,
none when ι = 0, and one per controller power ρ_i ≠ 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.schemes import ESTIMATE, TS, Advance, Assign, Evaluate, Expr, Num, Product, Scheme, Step, Sum, Vec


@dataclass(frozen=True)
class Scalar:
    """The C spelling of one scalar type: its name, literal suffix and libm functions."""

    ctype: str
    suffix: str
    digits: int
    pow: str
    fabs: str
    copysign: str
    exp2: str
    log2: str

    def power(self, base: str, exponent: str, how: str) -> str:
        """``base`` (≥ 0) to ``exponent``: libm's pow, or exp2(exponent·log2(base)) (``codegen.pow``).

        exp2log2 is the cheaper pair of calls; its relative error is about
        (|exponent·log2 base| + 2)·2^-52 (POW_ACCURACY), pow's under one ulp. A zero base
        gives log2 = −inf and exp2(−inf) = 0, pow's answer for a positive exponent.

        Examples
        --------
        >>> SCALARS["float"].power("a", "R", "exp2log2")
        'exp2f(R * log2f(a))'
        """
        return f"{self.exp2}({exponent} * {self.log2}({base}))" if how == "exp2log2" else f"{self.pow}({base}, {exponent})"

    def literal(self, value: Fraction | int | float, what: str = "a constant") -> str:
        """The C literal of ``value``; SpecError when the type cannot hold it.

        Examples
        --------
        >>> SCALARS["double"].literal(Fraction(1, 3)), SCALARS["float"].literal(2)
        ('0.33333333333333331', '2.0f')
        """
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
    "double": Scalar("double", "", 17, "pow", "fabs", "copysign", "exp2", "log2"),
    "float": Scalar("float", "f", 9, "powf", "fabsf", "copysignf", "exp2f", "log2f"),
}
#: What the header says of each ``codegen.pow``: the powers' accuracy.
POW_ACCURACY = {
    "libm": "powers by libm pow (under 1 ulp)",
    "exp2log2": "powers as exp2(a*log2(x)), not pow: relative error up to about (|a*log2(x)| + 2)*2^-52, e.g. 8e-15 at x = 1e-14, a = 0.7 (37 ulp measured)",
}


class C99Printer:
    """Every C expression of one design; the templates only loop over these strings."""

    def __init__(self, design: Design) -> None:
        self.design = design
        self.name = design.name
        self.scalar = SCALARS[design.spec.codegen.scalar]
        self.pow = design.spec.codegen.pow

    def literal(self, value: Fraction | int | float, what: str = "a constant") -> str:
        return self.scalar.literal(value, what)

    def constant(self, which: str) -> str:
        """The macro of a constant private to ``NAME.c`` (trailing ``_``)."""
        return f"{self.name.upper()}_{which}_"

    def rhs_lines(self) -> list[str]:
        """dx = f(x, y, u) of eq. (11); x, dx, y, u are the C names in the template."""
        design, name, sc = self.design, self.name, self.scalar
        n, big_n = design.n, design.N
        lines = [f"const {name}_real e = y - x[0];"]
        linear = design.spec.observer.iota == 0
        if not linear:
            lines += [
                f"const {name}_real a = {sc.fabs}(e);",
                f"const {name}_real t = (a > 0) ? {sc.power('a', self.constant('IOTA'), self.pow)} : ({name}_real)0;",
                f"{name}_real g = e * t; /* sig(e)^(iota+1) */",
            ]
        for k in range(1, big_n + 1):
            term = "e" if linear else "g"
            parts = []
            if k < big_n:
                parts.append(f"x[{k}]")
            if k == n:
                parts.append(f"{self.constant('PSI0')} * u")
            parts.append(f"{self.constant(f'L{k}')} * {term}")
            lines.append(f"dx[{k - 1}] = {' + '.join(parts)};")
            if not linear and k < big_n:
                lines.append(f"g *= t; /* sig(e)^({k + 1}*iota+1) */")
        return lines

    def law_lines(self) -> list[str]:
        """u = ψ0⁻¹·(r^(n) − Σ c_{i+1}·sig(x̂_i − r^(i))^ρ_{i+1} − ξ̂_0), eq. (12), then saturation."""
        design, name, sc = self.design, self.name, self.scalar
        n = design.n
        lines = [f"{name}_real v = r[{n}] - x[{n}];", f"{name}_real d;"]
        for i in range(n):
            lines.append(f"d = x[{i}] - r[{i}];")
            c = self.constant(f"C{i + 1}")
            if design.rho[i] == 1:
                lines.append(f"v -= {c} * d;")
            else:
                power = sc.power(f"{sc.fabs}(d)", self.constant(f"RHO{i + 1}"), self.pow)
                lines.append(f"v -= {c} * {sc.copysign}({power}, d);")
        lines.append(f"v *= {self.constant('INV_PSI0')};")
        ctrl = design.spec.controller
        if ctrl.u_min is not None:
            lines.append(f"if (v < {self.constant('U_MIN')}) v = {self.constant('U_MIN')};")
        if ctrl.u_max is not None:
            lines.append(f"if (v > {self.constant('U_MAX')}) v = {self.constant('U_MAX')};")
        return lines

    def _vector(self, name: str) -> str:
        return "s->xhat" if name == ESTIMATE else name

    def expression(self, e: Expr, j: int) -> str:
        """Component ``j`` of ``e``, parenthesised exactly where the tree needs it."""
        if isinstance(e, Vec):
            return f"{self._vector(e.name)}[{j}]"
        if isinstance(e, Step):
            return f"{self.name.upper()}_TS" if e.key == TS else self.constant(e.key)
        if isinstance(e, Num):
            return str(e.value)
        left, right = self.expression(e.left, j), self.expression(e.right, j)
        if isinstance(e, Sum):
            # a left-nested sum reads as C's left-to-right order; a right-nested one needs ()
            return f"{left} + {self._wrap(e.right, right, (Sum,))}"
        return f"{self._wrap(e.left, left, (Sum,))} * {self._wrap(e.right, right, (Sum, Product))}"

    @staticmethod
    def _wrap(e: Expr, text: str, kinds: tuple[type, ...]) -> str:
        return f"({text})" if isinstance(e, kinds) else text

    def update_lines(self, scheme: Scheme) -> list[str]:
        """The observer update of ``scheme``, unrolled: gcc -O2 leaves these short loops
        rolled, and the rolled loop cost ~25 instructions per step of the paper's design
        (bench/step_cost.py)."""
        name, nx, states = self.name, f"{self.name.upper()}_NX", range(self.design.N)
        lines = [f"{name}_real {', '.join(f'{v}[{nx}]' for v in scheme.scratch)};"]
        for s in scheme.update:
            if isinstance(s, Evaluate):
                lines.append(f"{name}_rhs_({self._vector(s.at)}, y, u, {s.out});")
            elif isinstance(s, Assign):
                lines += [f"{s.out}[{j}] = {self.expression(s.value, j)};" for j in states]
            elif isinstance(s, Advance):
                lines += [f"s->xhat[{j}] += {self.expression(s.value, j)};" for j in states]
        return lines
