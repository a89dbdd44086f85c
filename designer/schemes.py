"""The observer's integration schemes: one registry entry per scheme.

A scheme advances eq. (11) over one sample period Ts with y and u held (DESIGN.md §3).
Its update is written once, here, as a short program over state-sized vectors
(:class:`Evaluate`, :class:`Solve`, :class:`Assign`, :class:`Advance`) whose expressions
are sums and products of vector components, small integers and multiples of Ts. Every
target prints that program with its own expression printer, so a new scheme is one entry
in :data:`SCHEMES` here plus its independent twin in ``rftc.verification.reference.law``;
a test fails when the two sets of names differ. An implicit stage is a :class:`Solve`:
the target solves it for eq. (11)'s chain structure (``rftc.designer.implicit``).

Each scheme also fixes the sample order (:data:`SAMPLE_ORDERS`): explicit schemes take
the *predictor* order (u_k from x̂_k, then x̂_{k+1} from y_k and u_k), the implicit one the
*current* order (x̂_k from y_k and u_{k−1} first, then u_k from x̂_k), DESIGN.md §3.

The expressions are trees, and printers must keep their shape: floating-point sums do
not reassociate, so ``a + (b + c)`` is not ``(a + b) + c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import SpecError

#: The vector that holds the estimate x̂; every other vector is the scheme's scratch.
ESTIMATE = "xhat"
#: The name of Ts itself in :class:`Step`; the other names are the scheme's constants.
TS = "TS"


@dataclass(frozen=True)
class Vec:
    """Component j of a state-sized vector (:data:`ESTIMATE` or a scratch vector)."""

    name: str


@dataclass(frozen=True)
class Step:
    """A multiple of Ts: :data:`TS` itself or one of the scheme's :class:`StepConstant`."""

    key: str


@dataclass(frozen=True)
class Num:
    """A small integer factor."""

    value: int


@dataclass(frozen=True)
class Sum:
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Product:
    left: Expr
    right: Expr


Expr = Vec | Step | Num | Sum | Product


@dataclass(frozen=True)
class Evaluate:
    """``out = f(at, y, u)``: one evaluation of the observer's right-hand side."""

    at: str
    out: str


@dataclass(frozen=True)
class Assign:
    """``out[j] = value`` for every state j."""

    out: str
    value: Expr


@dataclass(frozen=True)
class Advance:
    """``xhat[j] += value`` for every state j: the estimate's update."""

    value: Expr


@dataclass(frozen=True)
class Solve:
    """``out = f(at + step·out, y, u)``: an implicit stage, solved for ``out``."""

    at: str
    step: Step
    out: str


Statement = Evaluate | Solve | Assign | Advance

#: ``predictor``: u_k = law(x̂_k), then x̂_{k+1} = Φ(x̂_k, y_k, u_k).
#: ``current``: x̂_k = Φ(x̂_{k−1}, y_k, u_{k−1}), then u_k = law(x̂_k) (u_k depends on y_k).
SAMPLE_ORDERS = ("predictor", "current")


@dataclass(frozen=True)
class StepConstant:
    """A named multiple of Ts the update uses, e.g. ``HALF_TS`` = Ts/2."""

    key: str
    factor: Fraction
    what: str


@dataclass(frozen=True)
class Scheme:
    """One integration scheme of the observer.

    Attributes
    ----------
    name : str
        The spec's ``codegen.scheme`` value.
    title : str
        How prose names it ("RK4 evaluates the observer 4 times").
    scratch : tuple of str
        The state-sized scratch vectors the update needs, in declaration order.
    constants : tuple of StepConstant
        The multiples of Ts the update uses besides Ts itself.
    update : tuple of Statement
        The update of x̂ over one period, in order.
    order : str
        The sample order, one of :data:`SAMPLE_ORDERS`.
    """

    name: str
    title: str
    scratch: tuple[str, ...]
    constants: tuple[StepConstant, ...]
    update: tuple[Statement, ...]
    order: str = "predictor"

    def __post_init__(self) -> None:
        if self.order not in SAMPLE_ORDERS:
            raise ValueError(f"scheme {self.name}: order must be one of {SAMPLE_ORDERS}, got {self.order}")

    @property
    def evaluations(self) -> int:
        """Evaluations of the observer's right-hand side per step."""
        return sum(1 for s in self.update if isinstance(s, Evaluate))

    @property
    def solves(self) -> tuple[Solve, ...]:
        """The implicit stages, in order."""
        return tuple(s for s in self.update if isinstance(s, Solve))

    @property
    def law_after_observe(self) -> bool:
        """True in the current order: the law acts on the estimate corrected with y_k."""
        return self.order == "current"


def _rk4() -> Scheme:
    """Classic RK4: k1..k4 at x̂, x̂ + Ts/2·k1, x̂ + Ts/2·k2, x̂ + Ts·k3."""
    half, x = Step("HALF_TS"), Vec(ESTIMATE)
    update: list[Statement] = [Evaluate(ESTIMATE, "k1")]
    for step, k_in, k_out in ((half, "k1", "k2"), (half, "k2", "k3"), (Step(TS), "k3", "k4")):
        update += [Assign("z", Sum(x, Product(step, Vec(k_in)))), Evaluate("z", k_out)]
    # Ts/6·(k1 + 2·(k2 + k3) + k4): one multiplication by 2 instead of two
    weighted = Sum(Sum(Vec("k1"), Product(Num(2), Sum(Vec("k2"), Vec("k3")))), Vec("k4"))
    update.append(Advance(Product(Step("SIXTH_TS"), weighted)))
    constants = (StepConstant("HALF_TS", Fraction(1, 2), "Ts/2"), StepConstant("SIXTH_TS", Fraction(1, 6), "Ts/6"))
    return Scheme("rk4", "RK4", ("k1", "k2", "k3", "k4", "z"), constants, tuple(update))


#: Every scheme, by name; the spec's ``codegen.scheme`` and the CLI's ``--scheme`` accept these.
SCHEMES: dict[str, Scheme] = {
    s.name: s
    for s in (
        Scheme("euler", "forward Euler", ("dx",), (), (Evaluate(ESTIMATE, "dx"), Advance(Product(Step(TS), Vec("dx"))))),
        _rk4(),
        # backward Euler: dx = f(x̂ + Ts·dx, y, u), then x̂ += Ts·dx
        Scheme("implicit", "backward Euler", ("dx",), (), (Solve(ESTIMATE, Step(TS), "dx"), Advance(Product(Step(TS), Vec("dx")))), "current"),
    )
}


def get_scheme(name: str) -> Scheme:
    """The scheme called ``name``; a SpecError (exit 2) naming the choices otherwise.

    Examples
    --------
    >>> rk4 = get_scheme("rk4")
    >>> rk4.evaluations, [(c.key, str(c.factor)) for c in rk4.constants]
    (4, [('HALF_TS', '1/2'), ('SIXTH_TS', '1/6')])
    >>> get_scheme("euler").evaluations, get_scheme("euler").order
    (1, 'predictor')
    >>> implicit = get_scheme("implicit")
    >>> implicit.evaluations, len(implicit.solves), implicit.order
    (0, 1, 'current')
    >>> get_scheme("rk45")
    Traceback (most recent call last):
    ...
    rftc.designer.errors.SpecError: codegen.scheme: must be one of euler, rk4, implicit, got rk45
    """
    try:
        return SCHEMES[name]
    except KeyError:
        raise SpecError("codegen.scheme", f"must be one of {', '.join(SCHEMES)}", name) from None
