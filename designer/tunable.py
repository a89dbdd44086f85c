"""Run-time tunable parameters (``codegen.tunable``): which names exist and the rules on them.

A polynomial stated in bandwidth form is a family in (ω, ζ[, κ]) whose Routh certificate
holds for every positive value (``rftc.designer.symbolic``). ``codegen.tunable`` lists the
parameters of those families that the generated C may change at run time; the gains then
live in the state and ``NAME_set_<section>_<parameter>`` recomputes them
(``rftc.designer.targets.c99.tune``). This module holds only the names and the rules, so
that parsing a spec never imports sympy.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.polynomials import Characteristic

FIELD = "codegen.tunable"
SECTIONS = ("observer", "controller")
#: the spec's key of each parameter in a bandwidth table, and the family's symbol prefix
PARAMETERS = {"bandwidth": "omega", "damping": "zeta", "kappa": "kappa"}
#: the schemes whose C can take new gains: the implicit scheme's Newton solve is sized
#: for the spec's gains (its start and iteration count, rftc.designer.implicit)
SCHEMES = ("euler", "rk4")
#: what NAME_set_… returns
OK, OUTSIDE, UNREPRESENTABLE = 0, 1, 2


def names() -> tuple[str, ...]:
    """Every name ``codegen.tunable`` may hold, in the order the C declares them.

    Examples
    --------
    >>> names()[:3]
    ('observer.bandwidth', 'observer.damping', 'observer.kappa')
    """
    return tuple(f"{section}.{key}" for section in SECTIONS for key in PARAMETERS)


def c_name(parameter: str) -> str:
    """The suffix of the set function: ``observer.bandwidth`` -> ``observer_bandwidth``."""
    return parameter.replace(".", "_")


def symbol_name(parameter: str) -> str:
    """The family's symbol of ``parameter``: ``observer.bandwidth`` -> ``omega_o``."""
    section, key = parameter.split(".")
    return f"{PARAMETERS[key]}_{section[0]}"


def _absent(section: str, key: str, char: Characteristic) -> str:
    """Why the gains of ``char`` do not depend on ``key`` ("" when they do)."""
    if key == "kappa" and char.degree % 2 == 0:
        return f"{section}.poles has even degree {char.degree}: no (s + κ) factor"
    if key == "kappa" and not char.kappa_stated:
        return f"{section}.poles.kappa is not stated, so κ = ω: state it, or tune the bandwidth"
    if key != "kappa" and char.degree == 1 and (key == "damping" or char.kappa_stated):
        return f"{section}.poles has degree 1: p(s) = s + κ" + ("" if char.kappa_stated else " with κ = ω: tune the bandwidth")
    return ""


def check_tunable(raw: object, controller: Characteristic, observer: Characteristic, scheme: str) -> tuple[str, ...]:
    """The validated ``codegen.tunable`` list; SpecError naming the entry and the rule otherwise.

    Examples
    --------
    >>> from fractions import Fraction
    >>> band = Characteristic(2, bandwidth=Fraction(60), damping=Fraction(1), kappa=Fraction(60))
    >>> check_tunable(["controller.bandwidth"], band, Characteristic(3, gains=(1, 2, 3)), "euler")
    ('controller.bandwidth',)
    >>> check_tunable(["observer.bandwidth"], band, Characteristic(3, gains=(1, 2, 3)), "euler")
    Traceback (most recent call last):
    ...
    rftc.designer.errors.SpecError: codegen.tunable[0]: must name a parameter of a polynomial stated in bandwidth form (observer.poles = { bandwidth = … }); observer states gains, got observer.bandwidth
    """
    if not isinstance(raw, list):
        raise SpecError(FIELD, "must be an array of parameter names", raw)
    chars = {"controller": controller, "observer": observer}
    seen: list[str] = []
    for i, entry in enumerate(raw):
        field = f"{FIELD}[{i}]"
        if not isinstance(entry, str) or entry not in names():
            raise SpecError(field, f"must be one of {', '.join(names())}", entry)
        if entry in seen:
            raise SpecError(field, "must not repeat an earlier entry", entry)
        section, key = entry.split(".")
        char = chars[section]
        if char.form != "bandwidth":
            raise SpecError(
                field,
                f"must name a parameter of a polynomial stated in bandwidth form ({section}.poles = {{ bandwidth = … }}); {section} states {char.form}",
                entry,
            )
        why = _absent(section, key, char)
        if why:
            raise SpecError(field, f"must name a parameter the gains depend on; {why}", entry)
        seen.append(entry)
    check_scheme(seen, scheme)
    return tuple(seen)


def check_scheme(tunable: Sequence[str], scheme: str) -> None:
    """SpecError when parameters are ``tunable`` under a ``scheme`` whose C cannot take new gains."""
    if tunable and scheme not in SCHEMES:
        raise SpecError(FIELD, f"works with codegen.scheme {' or '.join(SCHEMES)} only (the implicit solve is sized for the spec's gains)", scheme)


def value_in_c(value: Fraction, scalar: str) -> Fraction:
    """The exact value ``NAME_set_…`` receives for ``value``: the nearest double (float)."""
    x = float(value)
    if scalar == "float":
        import numpy as np

        x = float(np.float32(x))
    return Fraction(x)
