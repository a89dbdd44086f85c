"""The implicit solve of the chain observer (eq. 11): one scalar equation, then back substitution.

A stage k = f(x + h·k, y, u) of an implicit scheme (backward Euler: h = Ts) reduces, for
the chain structure of eq. (11), to one equation in the innovation e = y − (x + h·k)_0
(DESIGN.md §3, "The implicit step")::

    g(e) = e + Σ_{k=1..N} a_k·sig(e)^(kι+1) = z,   a_k = h^k·ℓ_k,   z = y − Σ_i h^i·b_i,

b_i = x_i (+ h·ψ0·u for i = n−1). g is odd and strictly increasing: one root, with
sign(e) = sign(z) and |e| ≤ |z|. With ι = −p/q and s = |e|^(1/q), |g| is the polynomial
P(s) = s^r·Q(s^p), r = q − N·p ≥ 1, Q(v) = v^N + a_1·v^(N−1) + … + a_N, whose
coefficients are positive: convex and increasing for s > 0, so Newton from an upper
bound decreases monotonically to the root. ι = 0 has the closed form e = z/(1 + Σ a_k).

The start is the least of the N + 1 single-term bounds s ≤ (|z|/a_k)^(1/(q−kp))
(a_0 = 1), taken in logarithms: one log and one exp. The iteration count is fixed for a
design (embedded code has no data-dependent loops): the smallest count at which the
iteration, run here in the target's precision over |z| in :data:`Z_RANGE`, has settled
to :data:`SETTLED` units of its precision, from a log-spaced grid plus every |z| at which
two bounds cross (where the start is farthest from the root).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design
from rftc.designer.errors import SpecError

#: |z| over which the iteration count is chosen and its accuracy stated, per scalar type.
Z_RANGE = {"double": (1e-300, 1e3), "float": (1e-30, 1e3)}
#: Settled: within this many machine epsilons of where the iteration ends up.
SETTLED = 4
#: A design that needs more Newton iterations than this is refused (none we know does).
MAX_ITERATIONS = 40
_REFERENCE_ITERATIONS = 80  # "where the iteration ends up": far past quadratic convergence
_GRID_PER_DECADE = 20
_DTYPES: dict[str, type[np.floating]] = {"double": np.float64, "float": np.float32}


@dataclass(frozen=True)
class ChainSolve:
    """The numbers of one implicit solve of a design with step h.

    Attributes
    ----------
    h : Fraction
        The stage's step (Ts for backward Euler).
    a : tuple of Fraction
        a_1..a_N, a_k = h^k·ℓ_k.
    p, q : int
        ι = −p/q in lowest terms; p = 0, q = 1 for the linear observer (ι = 0).
    iterations : int
        Newton iterations from the upper bound; 0 for the closed form.
    settled : float
        Worst relative distance of s after ``iterations`` from where the iteration ends
        up, over ``z_range`` (the model run here, in the target's precision); 0 for ι = 0.
    z_range : tuple of float
        The range of |z| that ``iterations`` and ``settled`` cover.
    """

    h: Fraction
    a: tuple[Fraction, ...]
    p: int
    q: int
    iterations: int
    settled: float
    z_range: tuple[float, float]

    @property
    def linear(self) -> bool:
        return self.p == 0

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name
        return len(self.a)

    @property
    def r(self) -> int:
        """The power of s in the last term, q − N·p (≥ 1 because ι > −1/N)."""
        return self.q - self.N * self.p

    def degree(self, k: int) -> int:
        """The power of s in term k of P (k = 0 is the e term): q − k·p."""
        return self.q - k * self.p

    @property
    def inverse_gain(self) -> Fraction:
        """1/(1 + Σ a_k): the closed form's e = z·inverse_gain (ι = 0)."""
        return Fraction(1) / (1 + sum(self.a, Fraction(0)))


def _log_coefficients(a: tuple[Fraction, ...]) -> list[float]:
    """ln 1, ln a_1, …, ln a_N, each from the exact Fraction (no overflow on the way)."""
    return [0.0] + [math.log(v.numerator) - math.log(v.denominator) for v in a]


def newton_model(solve: ChainSolve, w: np.ndarray, iterations: int, scalar: str) -> np.ndarray:
    """s after ``iterations`` Newton steps for |z| = w, operation by operation as the
    generated C does them, in the scalar type's precision (numpy rounds each operation)."""
    dt = _DTYPES[scalar]
    w = w.astype(dt)
    a = [dt(float(v)) for v in solve.a]
    ln_a = [dt(v) for v in _log_coefficients(solve.a)]
    inv_d = [dt(1 / solve.degree(k)) for k in range(solve.N + 1)]
    with np.errstate(all="ignore"):
        ln_w = np.log(w)
        lam = ln_w * inv_d[0]
        for k in range(1, solve.N + 1):
            lam = np.minimum(lam, (ln_w - ln_a[k]) * inv_d[k])
        s = np.exp(lam)
        for _ in range(iterations):
            s = s - s * _newton_ratio(solve, s, w, a, dt)
    result: np.ndarray = s
    return result


def _power(x: np.ndarray, k: int) -> np.ndarray:
    """x^k by the binary method, as the printer writes it (C's order of products)."""
    result: np.ndarray | None = None
    base = x
    while k:
        if k & 1:
            result = base if result is None else result * base
        k >>= 1
        if k:
            base = base * base
    assert result is not None
    return result


def _newton_ratio(solve: ChainSolve, s: np.ndarray, w: np.ndarray, a: list[np.floating], dt: type[np.floating]) -> np.ndarray:
    """(P(s) − w)/(s·P'(s)): the Newton step relative to s."""
    v = _power(s, solve.p)
    big_q = v + a[0]
    d_q = np.ones_like(v)
    for coefficient in a[1:]:
        d_q = d_q * v + big_q
        big_q = big_q * v + coefficient
    sr = _power(s, solve.r)
    result: np.ndarray = (sr * big_q - w) / (sr * (dt(solve.r) * big_q + dt(solve.p) * v * d_q))
    return result


def crossings(solve: ChainSolve, low: float, high: float) -> list[float]:
    """Every |z| in [low, high] where two single-term bounds of the Newton start are equal:
    where the start is farthest from the root (two terms of g each alone equal |z|)."""
    ln_a = _log_coefficients(solve.a)
    out = []
    for j in range(solve.N + 1):
        for k in range(j + 1, solve.N + 1):
            dj, dk = solve.degree(j), solve.degree(k)
            ln_w = (ln_a[j] * dk - ln_a[k] * dj) / (dk - dj)
            if math.log(low) <= ln_w <= math.log(high):
                out.append(math.exp(ln_w))
    return out


def _grid(solve: ChainSolve, low: float, high: float) -> np.ndarray:
    """Log-spaced |z| plus the :func:`crossings`."""
    decades = math.log10(high) - math.log10(low)
    points = np.logspace(math.log10(low), math.log10(high), int(decades * _GRID_PER_DECADE) + 1)
    return np.concatenate([points, np.array(crossings(solve, low, high))])


def chain_solve(design: Design, h: Fraction, scalar: str) -> ChainSolve:
    """The implicit solve of ``design`` with step ``h``, its Newton count chosen for ``scalar``.

    Examples
    --------
    >>> from rftc.designer.spec.model import load_spec
    >>> from rftc.designer.design import derive
    >>> d = derive(load_spec("examples/paper-manipulator.toml"))
    >>> solve = chain_solve(d, d.spec.ts, "double")
    >>> solve.p, solve.q, solve.r, [str(a) for a in solve.a[:2]], solve.iterations
    (2, 15, 5, ['3/50', '18/12500'], 6)
    >>> chain_solve(d.baseline(), d.spec.ts, "double").iterations
    0
    """
    iota = design.spec.observer.iota
    a = tuple(h**k * ell for k, ell in enumerate(design.ell, 1))
    low, high = Z_RANGE[scalar]
    # below a_N·(smallest normal) the last term s^r ≈ |z|/a_N is subnormal and carries
    # fewer digits than the iteration could settle to: the range stops there
    low = max(low, 2 * float(a[-1]) * float(np.finfo(_DTYPES[scalar]).tiny))
    if iota == 0:
        return ChainSolve(h, a, 0, 1, 0, 0.0, (low, high))
    solve = ChainSolve(h, a, -iota.numerator, iota.denominator, 0, 0.0, (low, high))
    w = _grid(solve, low, high)
    final = newton_model(solve, w, _REFERENCE_ITERATIONS, scalar)
    eps = float(np.finfo(_DTYPES[scalar]).eps)
    for count in range(1, MAX_ITERATIONS + 1):
        with np.errstate(all="ignore"):
            distance = float(np.max(np.abs(newton_model(solve, w, count, scalar) / final - 1)))
        if distance <= SETTLED * eps:
            return ChainSolve(h, a, solve.p, solve.q, count, distance, (low, high))
    raise SpecError("codegen.scheme", f"the implicit solve of this design needs more than {MAX_ITERATIONS} Newton iterations", design.spec.codegen.scheme)
