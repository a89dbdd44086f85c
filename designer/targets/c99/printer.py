"""C99 spelling of a design: literals per scalar type, eqs. (11)/(12) and the scheme's update.

Literals. double: 17 significant digits (enough to round-trip every double), no suffix.
float: 9 significant digits of the nearest float (enough to round-trip every float),
suffix ``f``. Both always carry a decimal point or an exponent, so no literal is read as
an integer.

Cost: all N observer powers act on the same |e|, so sig(e)^(kι+1) = e·t^k with
t = |e|^ι is built by repeated multiplication from e (each partial product is
|e|^(kι+1) ≤ max(1, |e|), so nothing overflows); one ``pow`` per observer evaluation,
none when ι = 0, and one per controller power ρ_i ≠ 1. An implicit stage
(:class:`~rftc.designer.schemes.Solve`) is a function of its own: z by Horner, the
Newton start from one ``log`` and one ``exp``, a fixed number of Newton iterations in
s = |e|^(1/q) by multiplications only, then back substitution (``rftc.designer.implicit``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.implicit import ChainSolve, chain_solve
from rftc.designer.numbers import decimal_exponent
from rftc.designer.schemes import ESTIMATE, TS, Advance, Assign, Evaluate, Expr, Num, Product, Scheme, Solve, Step, Sum, Vec


@dataclass(frozen=True)
class Scalar:
    """The C spelling of one scalar type: its name, literal suffix and libm functions."""

    ctype: str
    suffix: str
    digits: int
    pow: str
    fabs: str
    copysign: str
    log: str
    exp: str
    exp2: str
    log2: str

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
            try:
                shown = f"{float(value):.6g}"
            except OverflowError:  # a Fraction past a double's range: its exponent
                shown = f"about 1e{decimal_exponent(Fraction(value))}"
            raise SpecError("codegen.scalar", f"{self.ctype} cannot hold {what} (overflows or underflows to 0)", shown)
        text = format(x, f".{self.digits}g")
        if not any(ch in text for ch in ".e"):
            text += ".0"
        return text + self.suffix


#: The libm functions the generated C may call, in the order their wrappers are printed.
_LIBM = ("pow", "exp2", "log2", "fabs", "copysign", "log", "exp")

SCALARS = {
    "double": Scalar("double", "", 17, "pow", "fabs", "copysign", "log", "exp", "exp2", "log2"),
    "float": Scalar("float", "f", 9, "powf", "fabsf", "copysignf", "logf", "expf", "exp2f", "log2f"),
}


def libm_names(scalar: Scalar, used: Iterable[str]) -> list[str]:
    """The libm names, at ``scalar``'s precision, of the functions ``used`` (``"pow"``, ...),
    in the order their wrappers are printed."""
    return [getattr(scalar, f) for f in _LIBM if f in set(used)]


#: What the header says of each ``codegen.pow``: the powers' accuracy.
POW_ACCURACY = {
    "libm": "powers by libm pow (under 1 ulp)",
    "exp2log2": "powers as exp2(a*log2(x)), not pow: relative error up to about (|a*log2(x)| + 2)*2^-52, e.g. 8e-15 at x = 1e-14, a = 0.7 (37 ulp measured)",
}


@dataclass(frozen=True)
class SolveFunction:
    """One static C function solving an implicit stage: its name, comment and body."""

    name: str
    comment: list[str]
    lines: list[str]


class C99Printer:
    """Every C expression of one design; the templates only loop over these strings."""

    def __init__(self, design: Design) -> None:
        self.design = design
        self.name = design.name
        self.scalar = SCALARS[design.spec.codegen.scalar]
        self.pow = design.spec.codegen.pow
        self._solves: dict[str, ChainSolve] = {}
        # A multi-joint controller prints one design per joint into one file: each joint's
        # constants and functions carry its own tag, and its estimate is a slice (c99_joints)
        self.tag = design.name
        self.estimate = "s->xhat"
        self.nx_macro = f"{design.name.upper()}_NX"
        #: the observer gains the update hands the right-hand side with ``codegen.tunable``
        self.ell = "s->ell"
        self._used: set[str] = set()

    def literal(self, value: Fraction | int | float, what: str = "a constant") -> str:
        return self.scalar.literal(value, what)

    def call(self, function: str, *args: str) -> str:
        """A call of the file's wrapper of the libm function ``function`` (``"pow"``, ``"fabs"``, ...)."""
        self._used.add(function)
        return f"{self.name}_{function}_({', '.join(args)})"

    def power(self, base: str, exponent: str) -> str:
        """``base`` (≥ 0) to ``exponent`` through the wrappers: libm's pow, or
        exp2(exponent·log2(base)) (``codegen.pow``).

        exp2log2 is the cheaper pair of calls; its relative error is about
        (|exponent·log2 base| + 2)·2^-52 (POW_ACCURACY), pow's under one ulp. A zero base
        gives log2 = −inf and exp2(−inf) = 0, pow's answer for a positive exponent.
        """
        if self.pow == "exp2log2":
            return self.call("exp2", f"{exponent} * {self.call('log2', base)}")
        return self.call("pow", base, exponent)

    def used(self) -> frozenset[str]:
        """The libm functions (``"pow"``, ``"fabs"``, ...) :meth:`call` has called so far."""
        return frozenset(self._used)

    def libm_functions(self) -> list[str]:
        """The libm functions of the wrappers :meth:`call` has used, by their names at the
        scalar's precision (``libm_names``): what the header says the C calls."""
        return libm_names(self.scalar, self._used)

    def math_lines(self) -> list[str]:
        """The wrappers :meth:`call` has used: each converts to and from the libm function's own
        type, so that a ``NAME_REAL`` other than ``codegen.scalar`` builds under -Wconversion
        and -Wdouble-promotion; at the generated type every conversion is the identity."""
        real, sc = f"{self.name}_real", self.scalar
        out = []
        for function in _LIBM:
            if function in self._used:
                params = ["x", "a"] if function in ("pow", "copysign") else ["x"]
                args = ", ".join(f"({sc.ctype}){p}" for p in params)
                decl = ", ".join(f"{real} {p}" for p in params)
                out.append(f"static inline {real} {self.name}_{function}_({decl}) {{ return ({real}){getattr(sc, function)}({args}); }}")
        return out

    def constant(self, which: str) -> str:
        """The macro of a constant private to ``NAME.c`` (trailing ``_``)."""
        return f"{self.tag.upper()}_{which}_"

    def gain(self, symbol: str, k: int) -> str:
        """Gain ``symbol``_k ("L" or "C"): a macro, or with ``codegen.tunable`` the array
        the function was handed from the state (``rftc.designer.targets.c99.tune``)."""
        return f"{symbol}[{k - 1}]" if self.design.spec.codegen.tunable else self.constant(f"{symbol}{k}")

    def rhs_lines(self) -> list[str]:
        """dx = f(x, y, u) of eq. (11); x, dx, y, u are the C names in the template."""
        design, name = self.design, self.name
        n, big_n = design.n, design.N
        lines = [f"const {name}_real e = y - x[0];"]
        linear = design.spec.observer.iota == 0
        if not linear:
            lines += [
                f"const {name}_real a = {self.call('fabs', 'e')};",
                f"const {name}_real t = (a > 0) ? {self.power('a', self.constant('IOTA'))} : ({name}_real)0;",
                f"{name}_real g = e * t; /* sig(e)^(iota+1) */",
            ]
        for k in range(1, big_n + 1):
            term = "e" if linear else "g"
            parts = []
            if k < big_n:
                parts.append(f"x[{k}]")
            if k == n:
                parts.append(f"{self.constant('PSI0')} * u")
            parts.append(f"{self.gain('L', k)} * {term}")
            lines.append(f"dx[{k - 1}] = {' + '.join(parts)};")
            if not linear and k < big_n:
                lines.append(f"g *= t; /* sig(e)^({k + 1}*iota+1) */")
        return lines

    def law_lines(self, scaled: bool = True) -> list[str]:
        """u = ψ0⁻¹·(r^(n) − Σ c_{i+1}·sig(x̂_i − r^(i))^ρ_{i+1} − ξ̂_0), eq. (12), then saturation.

        ``scaled=False`` stops at v = r^(n) − Σ … − ξ̂_0, the commanded n-th derivative: a
        multi-joint law scales by M0(q) and saturates the torque instead (eq. 20)."""
        design, name = self.design, self.name
        n = design.n
        lines = [f"{name}_real v = r[{n}] - x[{n}];", f"{name}_real d;"]
        for i in range(n):
            # float: x^_0 is xhat[0] + x0_lo (update_lines); x[0] - r[0] is exact near r, then the low part
            low = " + x0_lo" if i == 0 and self.two_float_estimate() else ""
            lines.append(f"d = x[{i}] - r[{i}]{low};")
            c = self.gain("C", i + 1)
            if design.rho[i] == 1:
                lines.append(f"v -= {c} * d;")
            else:
                power = self.power(self.call("fabs", "d"), self.constant(f"RHO{i + 1}"))
                lines.append(f"v -= {c} * {self.call('copysign', power, 'd')};")
        if not scaled:
            return lines
        lines.append(f"v *= {self.constant('INV_PSI0')};")
        ctrl = design.spec.controller
        if ctrl.u_min is not None:
            lines.append(f"if (v < {self.constant('U_MIN')}) v = {self.constant('U_MIN')};")
        if ctrl.u_max is not None:
            lines.append(f"if (v > {self.constant('U_MAX')}) v = {self.constant('U_MAX')};")
        return lines

    def _vector(self, name: str) -> str:
        return self.estimate if name == ESTIMATE else name

    def expression(self, e: Expr, j: int) -> str:
        """Component ``j`` of ``e``, parenthesised exactly where the tree needs it."""
        if isinstance(e, Vec):
            return f"{self._vector(e.name)}[{j}]"
        if isinstance(e, Step):
            # TS_ is NAME_TS cast to NAME_real, like every constant: an overriding NAME_REAL
            # then meets no literal of the generated type's width
            return self.constant(e.key)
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
        name, nx, states = self.name, self.nx_macro, range(self.design.N)
        lines = [f"{name}_real {', '.join(f'{v}[{nx}]' for v in scheme.scratch)};"]
        for s in scheme.update:
            if isinstance(s, Evaluate):
                lines.append(f"{self.tag}_rhs_({self._vector(s.at)}, y, u, {s.out}{f', {self.ell}' if self.design.spec.codegen.tunable else ''});")
            elif isinstance(s, Solve):
                lines.append(f"{self.solve_name(s.step)}({self._vector(s.at)}, y, u, {s.out});")
            elif isinstance(s, Assign):
                lines += [f"{s.out}[{j}] = {self.expression(s.value, j)};" for j in states]
            elif isinstance(s, Advance):
                lines += [f"{self.estimate}[{j}] += {self.expression(s.value, j)};" for j in states]
        return self._offset(lines) if self.two_float_estimate() else lines

    def two_float_estimate(self) -> bool:
        """Float keeps x^_0 as two floats (:meth:`_offset`); that pair lives in the
        single-joint state only, so a multi-joint float build runs on one float x^_0."""
        return self.scalar.ctype == "float" and self.estimate == "s->xhat"

    def _offset(self, lines: list[str]) -> list[str]:
        """Float: the update in coordinates relative to hi = xhat[0], with x^_0 kept as the
        unevaluated sum xhat[0] + xhat0_lo of two floats.

        x^_0 enters eq. (11) only through e = y − x^_0, so shifting y and x^_0 by hi changes
        nothing in exact arithmetic; in float it keeps the update's small increments
        Ts·dx_0 from being rounded away against a large |x^_0| (at 1000 rad one ulp is
        6.1e-5 rad). y − hi is exact near hi (Sterbenz); TwoSum, which needs no FMA and
        is exact in round-to-nearest, splits the new x^_0 back into two floats."""
        real = f"{self.name}_real"
        return [
            f"const {real} x0_hi = s->xhat[0]; /* x^_0 = x0_hi + xhat0_lo: the update runs on x^_0 - x0_hi */",
            f"{real} x0_sum, x0_part;",
            lines[0],
            "y -= x0_hi;",
            "s->xhat[0] = s->xhat0_lo;",
            *lines[1:],
            "x0_sum = x0_hi + s->xhat[0]; /* TwoSum: x0_sum + xhat0_lo = x0_hi + xhat[0] exactly */",
            "x0_part = x0_sum - x0_hi;",
            "s->xhat0_lo = (x0_hi - (x0_sum - x0_part)) + (s->xhat[0] - x0_part);",
            "s->xhat[0] = x0_sum;",
        ]

    # ---- implicit stages -------------------------------------------------------------

    def solve_name(self, step: Step) -> str:
        """The static function that solves the implicit stages of step ``step``."""
        return f"{self.tag}_solve_{step.key.lower()}_"

    def chain_solve(self, scheme: Scheme, step: Step) -> ChainSolve:
        """The numbers of the implicit solve with step ``step`` (cached per step)."""
        if step.key not in self._solves:
            ts = self.design.spec.ts
            factors = {c.key: c.factor for c in scheme.constants}
            h = ts if step.key == TS else ts * factors[step.key]
            self._solves[step.key] = chain_solve(self.design, h, self.scalar.ctype)
        return self._solves[step.key]

    def _steps(self, scheme: Scheme) -> list[Step]:
        """The distinct steps of ``scheme``'s implicit stages, in order of appearance."""
        return list(dict.fromkeys(s.step for s in scheme.solves))

    def solve_constants(self, scheme: Scheme) -> list[tuple[str, str]]:
        """The macros the solve functions use: a_k; ln a_k and 1/(q − kp), or 1/(1 + Σ a_k)."""
        out: list[tuple[str, str]] = []
        for step in self._steps(scheme):
            sol, key = self.chain_solve(scheme, step), step.key
            out.append((self.constant(f"{key}_PSI0"), self.literal(sol.h * self.design.spec.psi0, "h*psi0 of the implicit stage")))
            if sol.linear:
                out.append((self.constant(f"{key}_INV_G"), self.literal(sol.inverse_gain, "1/(1 + sum a_k)")))
                continue
            out += [(self.constant(f"{key}_A{k}"), self.literal(a, f"a_{k} = h^{k}*l_{k}")) for k, a in enumerate(sol.a, 1)]
            for k, a in enumerate(sol.a, 1):
                out.append((self.constant(f"{key}_LNA{k}"), self.literal(math.log(a.numerator) - math.log(a.denominator), f"ln a_{k}")))
            out += [(self.constant(f"INV_D{k}"), self.literal(Fraction(1, sol.degree(k)), f"1/(q - {k}p)")) for k in range(sol.N + 1)]
        return list(dict.fromkeys(out))

    def solve_functions(self, scheme: Scheme) -> list[SolveFunction]:
        """One function per distinct step of ``scheme``'s implicit stages; none for explicit schemes."""
        return [self._solve_function(scheme, step) for step in self._steps(scheme)]

    def _power_lines(self, target: str, base: str, k: int) -> list[str]:
        """``target = base^k`` by the binary method (rftc.designer.implicit._power's order)."""
        lines, have, square = [], False, base
        while k:
            if k & 1:
                lines.append(f"{target} = {target} * {square};" if have else f"{target} = {square};")
                have = True
            k >>= 1
            if k:
                lines.append(f"b = {square} * {square};")
                square = "b"
        return lines

    def _solve_function(self, scheme: Scheme, step: Step) -> SolveFunction:
        design, name, sc = self.design, self.name, self.scalar
        sol, key, real = self.chain_solve(scheme, step), step.key, f"{name}_real"
        n, big_n, h = design.n, design.N, self.expression(step, 0)
        psi = f"{self.constant(f'{key}_PSI0')} * u"
        # z = (y − b_0) − h·(b_1 + h·(b_2 + …)) by Horner from the bottom; b_{n−1} carries
        # h·ψ0·u. y − x_0 first: it is exact (Sterbenz) and z is far smaller than y, so
        # the rounding left in z is that of the h·(…) term alone
        lines = [f"{real} z = x[{big_n - 1}];"]
        for j in range(big_n - 2, -1, -1):
            b = f"x[{j}] + {psi}" if j == n - 1 else f"x[{j}]"
            if j:
                lines.append(f"z = {b} + {h} * z;")
            elif n == 1:
                lines.append(f"z = y - x[0] - {psi} - {h} * z;")
            else:
                lines.append(f"z = y - x[0] - {h} * z;")
        comment = [
            f"k = f(x + h*k, y, u) for eq. (11), h = {_step_words(key)}: backward Euler of the chain reduces to one",
            "scalar equation g(e) = e + sum_k a_k*sig(e)^(k*iota+1) = z in e = y - (x + h*k)_0, with",
            "a_k = h^k*l_k and z = y - sum_i h^i*b_i; then k follows by back substitution (DESIGN.md section 3).",
        ]
        if sol.linear:
            comment.append("iota = 0: g(e) = e*(1 + sum_k a_k), so e = z/(1 + sum_k a_k) exactly.")
            lines.append(f"const {real} ph = z * {self.constant(f'{key}_INV_G')};")
        else:
            p, r, its = sol.p, sol.r, sol.iterations
            low, high = sol.z_range
            comment += [
                f"iota = -{p}/{sol.q}: in s = |e|^(1/{sol.q}), |g| = s^{r}*Q(s^{p}) with Q(v) = v^N + a_1 v^(N-1) + ... + a_N,",
                "a polynomial with positive coefficients: Newton from the least single-term upper",
                f"bound decreases monotonically to the root. {its} iterations settle it to {sol.settled:.1e}",
                f"(relative, in s) for |z| in [{low:.3g}, {high:.3g}] in {sc.ctype} (rftc.designer.implicit).",
            ]
            lines += [
                "/* z = 0 gives e = 0 through sgn; w = 1 keeps the iteration finite meanwhile */",
                f"const {real} w = (z != 0) ? {self.call('fabs', 'z')} : ({real})1;",
                f"const {real} sgn = (z > 0) ? ({real})1 : ((z < 0) ? ({real})-1 : ({real})0);",
                f"const {real} lw = {self.call('log', 'w')};",
                f"{real} lam = lw * {self.constant('INV_D0')}, c, s, v, q, dq, sr, b, ph;",
                "int i;",
            ]
            for k in range(1, big_n + 1):
                lines.append(f"c = (lw - {self.constant(f'{key}_LNA{k}')}) * {self.constant(f'INV_D{k}')};")
                lines.append("if (c < lam) lam = c;")
            lines.append(f"s = {self.call('exp', 'lam')}; /* the least of the bounds s <= (|z|/a_k)^(1/(q - k*p)) */")
            newton = [*self._power_lines("v", "s", p), f"q = v + {self.constant(f'{key}_A1')};", f"dq = ({real})1;"]
            for k in range(2, big_n + 1):
                newton += ["dq = dq * v + q;", f"q = q * v + {self.constant(f'{key}_A{k}')};"]
            newton += self._power_lines("sr", "s", r)
            newton.append(f"s -= s * ((sr * q - w) / (sr * (({real}){self.literal(r)} * q + ({real}){self.literal(p)} * v * dq)));")
            lines.append(f"for (i = 0; i < {its}; ++i) {{ /* Newton on s^{r}*Q(s^{p}) = |z|: a fixed count */")
            lines += [f"    {ln}" for ln in newton]
            lines.append("}")
            lines += self._power_lines("v", "s", p) + self._power_lines("sr", "s", r)
            lines.append(f"ph = sgn * sr; /* sig(e)^({big_n}*iota+1) = sgn*s^{r} */")
        for j in range(big_n - 1, -1, -1):
            parts = [] if j == big_n - 1 else [f"x[{j + 1}] + {h} * k[{j + 1}]"]
            if j == n - 1:
                parts.append(f"{self.constant('PSI0')} * u")
            parts.append(f"{self.constant(f'L{j + 1}')} * ph")
            if j < big_n - 1 and not sol.linear:
                lines.append(f"ph *= v; /* sig(e)^({f'{j + 1}*' if j else ''}iota+1) */")
            lines.append(f"k[{j}] = {' + '.join(parts)};")
        return SolveFunction(self.solve_name(step), comment, lines)


def call_sites(text: str, name: str, function: str) -> int:
    """Calls of design ``name``'s wrapper of the libm ``function`` in its C ``text`` (the
    wrapper's own definition is not a call).

    Examples
    --------
    >>> text = "static inline p_real p_pow_(p_real x, p_real a) { ... }\\n v = p_pow_(p_fabs_(d), R) + p_pow_(a, I);"
    >>> call_sites(text, "p", "pow"), call_sites(text, "p", "fabs")
    (2, 1)
    """
    return len(re.findall(rf"(?<!_real )\b{name}_{function}_\(", text))


def _step_words(key: str) -> str:
    """How the comment names a step: Ts itself or the scheme's constant."""
    return "Ts" if key == TS else key
