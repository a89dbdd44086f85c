"""A spec at run-time settings of its ``codegen.tunable`` parameters: the spec a
regeneration at those values would read (``rftc verify --set``). Apart from
``rftc.designer.tunable`` (the names and rules, which ``spec`` imports) so that neither
module imports the other."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction
from rftc.designer.spec.model import Spec


def at_values(spec: Spec, settings: dict[str, Fraction]) -> Spec:
    """``spec`` with the tunable parameters set to ``settings``: the spec a regeneration at
    those values would read. SpecError for a name ``codegen.tunable`` does not list.

    Examples
    --------
    >>> from rftc.designer.spec.model import load_spec
    >>> spec = load_spec("examples/paper-manipulator.toml")
    >>> at_values(spec, {"observer.bandwidth": Fraction(150)})
    Traceback (most recent call last):
    ...
    rftc.designer.errors.SpecError: --set: must name a parameter of codegen.tunable (none), got observer.bandwidth
    """
    chars = {"controller": spec.controller.poles, "observer": spec.observer.poles}
    for parameter, value in settings.items():
        if parameter not in spec.codegen.tunable:
            raise SpecError("--set", f"must name a parameter of codegen.tunable ({', '.join(spec.codegen.tunable) or 'none'})", parameter)
        if not value > 0:
            raise SpecError("--set", f"{parameter} must be > 0 (the certified set)", format_fraction(value))
        section, key = parameter.split(".")
        char = chars[section]
        omega = value if key == "bandwidth" else char.bandwidth
        zeta = value if key == "damping" else char.damping
        # κ = ω where the spec does not state κ
        kappa = value if key == "kappa" else (char.kappa if char.kappa_stated else omega)
        chars[section] = dataclasses.replace(char, bandwidth=omega, damping=zeta, kappa=kappa)
    return dataclasses.replace(
        spec,
        controller=dataclasses.replace(spec.controller, poles=chars["controller"]),
        observer=dataclasses.replace(spec.observer, poles=chars["observer"]),
    )
