"""C lines of the arm model's M0(q), printed from the same closed form the plant uses.

``rftc.designer.rigs.arm_model.inertia(q, p, ops)`` is evaluated with sympy symbols for q and
the nominal parameters as exact rationals, so each coefficient is one exact number
(rounded once, by the target's literal printer); sympy's common-subexpression
elimination shares the cos φ terms between entries. One fact, one place: the plant
(CasADi, ``ops=casadi``), the reference (floats, ``ops=math``) and this C all come from
that one function.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import sympy

from rftc.designer.rigs.arm_model import ArmParams, inertia

Literal = Callable[[Fraction], str]


def _print(e: sympy.Expr, literal: Literal, names: dict[sympy.Symbol, str], real: str) -> str:
    """C of a sympy expression made of +, ×, integer powers, cos, sin, symbols and rationals."""

    def go(x: sympy.Expr) -> str:
        if x.is_Symbol:
            return names[x]
        if x.is_Rational:
            return literal(Fraction(int(x.p), int(x.q)))
        if isinstance(x, (sympy.cos, sympy.sin)):
            return f"{type(x).__name__}{'f' if real == 'float' else ''}({go(x.args[0])})"
        if x.is_Add:
            out = go(x.args[0])
            for term in x.args[1:]:
                out += f" + {go(term)}"
            return f"({out})"
        if x.is_Mul:
            return " * ".join(go(a) for a in x.args)
        if x.is_Pow and x.exp.is_Integer and int(x.exp) > 0:
            return " * ".join([f"({go(x.base)})"] * int(x.exp))
        raise ValueError(f"the arm model's M0(q) has a term this printer does not print: {x}")

    text = go(e)
    return text[1:-1] if text.startswith("(") and text.endswith(")") and e.is_Add else text


def inertia_lines(params: ArmParams, literal: Literal, real: str, ctype: str) -> list[str]:
    """C statements filling ``m[i*J + j]`` (row-major) with M0(q) from ``q[0..J-1]``.

    ``literal`` prints an exact number as a C literal of the scalar type; ``real`` is the
    C type name of locals; ``ctype`` ("double" or "float") picks cos or cosf.
    """
    size = params.joints
    q = sympy.symbols(f"q0:{size}")
    exact = params.map(lambda v: sympy.Rational(Fraction(v).numerator, Fraction(v).denominator))
    m = inertia(list(q), exact, sympy)
    upper = [sympy.sympify(m[i][j]) for i in range(size) for j in range(i, size)]
    shared, reduced = sympy.cse(upper, symbols=sympy.numbered_symbols("w"))
    names: dict[sympy.Symbol, str] = {s: f"q[{i}]" for i, s in enumerate(q)}
    lines = []
    for symbol, value in shared:
        lines.append(f"const {real} {symbol} = {_print(value, literal, names, ctype)};")
        names[symbol] = str(symbol)
    k = 0
    for i in range(size):
        for j in range(i, size):
            lines.append(f"m[{i * size + j}] = {_print(reduced[k], literal, names, ctype)};")
            k += 1
    for i in range(size):
        for j in range(i):
            lines.append(f"m[{i * size + j}] = m[{j * size + i}]; /* symmetric */")
    return lines
