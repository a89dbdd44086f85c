"""derive(spec) -> Design: gains, powers, conditions and Hurwitz certificates, all exact."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from rftc.designer.errors import CheckFailed, SpecError
from rftc.designer.hurwitz import Certificate, routh
from rftc.designer.numbers import MAX_EXACT_DIGITS, decimal_exponent, printable
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.polynomials import Characteristic, coefficients, roots_match
from rftc.designer.powers import (
    Condition,
    controller_powers,
    iota_conditions,
    observer_powers,
    recursion_conditions,
    rho_conditions,
)
from rftc.designer.spec.model import Spec


@dataclass(frozen=True)
class Design:
    """Everything derived from a Spec. Gains and powers are exact Fractions.

    ``c[i]`` is c_{i+1}, the gain on x̂_i − r^(i); p_c = s^n + c_n s^(n−1) + … + c_1.
    ``ell[k-1]`` is ℓ_k, the gain of observer equation k; p_o = s^N + ℓ_1 s^(N−1) + … + ℓ_N.
    ``rho[i]`` is ρ_{i+1}; ``varrho[k-1]`` is the power k·ι+1 of observer equation k.
    ``roots_confirmed_*`` is None when no poles were stated (bandwidth or gains form).
    """

    spec: Spec
    c: tuple[Fraction, ...]
    rho: tuple[Fraction, ...]
    ell: tuple[Fraction, ...]
    varrho: tuple[Fraction, ...]
    hurwitz_controller: Certificate
    hurwitz_observer: Certificate
    roots_confirmed_controller: bool | None
    roots_confirmed_observer: bool | None
    conditions: tuple[Condition, ...]
    warnings: tuple[str, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n(self) -> int:
        return self.spec.n

    @property
    def m(self) -> int:
        return self.spec.m

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name
        return self.spec.N

    @property
    def is_linear(self) -> bool:
        """ι = 0 and ρ = 1: the GPIO observer with the GPI law (eq. 21)."""
        return self.spec.observer.iota == 0 and self.spec.controller.rho == 1

    @property
    def certified(self) -> bool:
        """Both characteristic polynomials proved Hurwitz, and stated poles confirmed."""
        confirmed = (self.roots_confirmed_controller, self.roots_confirmed_observer)
        return self.hurwitz_controller.hurwitz and self.hurwitz_observer.hurwitz and False not in confirmed

    def _repr_html_(self) -> str:
        """Gains, powers and the bandwidth formulas, for Jupyter."""
        from rftc.designer.html_view import design_html

        return design_html(self)

    def require_certified(self, spec_path: str) -> Design:
        """This design, or CheckFailed (exit 1) when it is not certified: code, verification
        and reports are only made for certified designs."""
        if not self.certified:
            raise CheckFailed(f"{self.name}: the design is not certified Hurwitz; run rftc design {spec_path}")
        return self

    def baseline(self) -> Design:
        """The linear design the reports compare against: the spec's ``[comparison]`` (the
        linear GPIO/GPI design rftc tune tuned for the same sensor) when it states one, else
        the linear GPIO/GPI design with the same poles (the paper's untuned gains, eq. 21)."""
        return derive(self.spec.comparison_peer())

    @property
    def compared_with_tuned_peer(self) -> bool:
        """Whether :meth:`baseline` is a tuned linear peer rather than the paper-gains baseline."""
        return self.spec.comparison is not None


def _confirm(char: Characteristic, coeffs: tuple[Fraction, ...]) -> bool | None:
    return roots_match(coeffs, char.poles) if char.form == "poles" else None


def _warnings(spec: Spec, rho: Fraction, ell: tuple[Fraction, ...]) -> list[str]:
    out = []
    if rho < 1:
        out.append(
            f"controller: Lemma 2 guarantees finite-time stability only for ρ in some (1−δ, 1) "
            f"that the theorem does not compute; ρ = {ff(rho)} is not covered by it and can only be checked by simulation"
        )
    if (spec.observer.iota == 0) != (rho == 1):
        out.append("mixed design: one of observer and law is linear, the other finite-time; the paper treats neither mix")
    if spec.observer.relax_parity:
        out.append("observer.relax_parity: ι need not be −(even)/(odd); Lemma 1 as stated does not cover this ι")
    return out


_DOUBLE_HIGH, _DOUBLE_LOW = Fraction(10) ** 300, Fraction(10) ** -300


def _stated(section: str, char: Characteristic) -> str:
    return f"{section}.{'gains' if char.form == 'gains' else 'poles'}"


def _representable(gains: tuple[Fraction, ...], field: str, symbol: str) -> None:
    """Gains go into double arithmetic downstream: refuse ones a double cannot hold, and
    ones whose exact form is too long to print (both before the Routh array runs on them)."""
    for k, value in enumerate(gains, 1):
        if value != 0 and not _DOUBLE_LOW <= abs(value) <= _DOUBLE_HIGH:
            side = "beyond the range of a double (> 1e300)" if abs(value) > 1 else "below the range of a double (< 1e-300)"
            raise SpecError(field, f"gives a gain {symbol}_{k} {side}", f"about 1e{decimal_exponent(value)}")
        if not printable(value):
            raise SpecError(field, f"gives a gain {symbol}_{k} whose exact value needs more than {MAX_EXACT_DIGITS} digits; use fewer digits")


def derive(spec: Spec) -> Design:
    """Derive gains, powers and certificates; every quantity is an exact Fraction."""
    pc = coefficients(spec.controller.poles)
    po = coefficients(spec.observer.poles)
    ctrl_field, obs_field = _stated("controller", spec.controller.poles), _stated("observer", spec.observer.poles)
    _representable(tuple(reversed(pc)), ctrl_field, "c")
    _representable(po, obs_field, "l")
    hurwitz_controller, hurwitz_observer = routh(pc, ctrl_field), routh(po, obs_field)
    rho = controller_powers(spec.controller.rho, spec.n)
    conditions = [
        *rho_conditions(spec.controller.rho),
        *recursion_conditions(rho),
        *iota_conditions(spec.observer.iota, spec.N, spec.observer.relax_parity),
    ]
    return Design(
        spec=spec,
        c=tuple(reversed(pc)),
        rho=rho,
        ell=po,
        varrho=observer_powers(spec.observer.iota, spec.N),
        hurwitz_controller=hurwitz_controller,
        hurwitz_observer=hurwitz_observer,
        roots_confirmed_controller=_confirm(spec.controller.poles, pc),
        roots_confirmed_observer=_confirm(spec.observer.poles, po),
        conditions=tuple(conditions),
        warnings=tuple(_warnings(spec, spec.controller.rho, po)),
    )
