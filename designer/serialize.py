"""The JSON object of a Design (DESIGN.md §5): exact numbers as strings, floats beside."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from rftc.designer.design import Design
from rftc.designer.hurwitz import Certificate
from rftc.designer.numbers import format_fraction, format_pole
from rftc.designer.polynomials import Characteristic


def _exact(values: tuple[Fraction, ...]) -> list[str]:
    return [format_fraction(v) for v in values]


def _floats(values: tuple[Fraction, ...]) -> list[float]:
    return [float(v) for v in values]


def _certificate(cert: Certificate, confirmed: bool | None) -> dict[str, Any]:
    return {
        "hurwitz": cert.hurwitz,
        "routh_first_column": _exact(cert.first_column),
        "reason": cert.reason,
        "roots_confirmed": confirmed,
    }


def _statement(char: Characteristic) -> dict[str, Any]:
    if char.form == "poles":
        return {"form": "poles", "poles": [format_pole(p) for p in char.poles]}
    if char.form == "bandwidth":
        return {
            "form": "bandwidth",
            "bandwidth": format_fraction(char.bandwidth or Fraction(0)),
            "damping": format_fraction(char.damping or Fraction(0)),
            "kappa": format_fraction(char.kappa or Fraction(0)),
        }
    return {"form": "gains"}


def _symbolic(design: Design) -> dict[str, Any]:
    chars = {"controller": design.spec.controller.poles, "observer": design.spec.observer.poles}
    out: dict[str, Any] = {which: {"path": char.path} for which, char in chars.items()}
    if any(char.form == "bandwidth" for char in chars.values()):
        from rftc.designer import symbolic  # sympy loads only for designs that need it

        for which, entry in symbolic.with_printed(chars["controller"], chars["observer"]).items():
            if entry is not None:
                out[which] = symbolic.family_to_dict(*entry)
    return out


def design_to_dict(design: Design) -> dict[str, Any]:
    spec = design.spec
    return {
        "name": design.name,
        "n": design.n,
        "m": design.m,
        "linear": design.is_linear,
        "certified": design.certified,
        "input_gain": format_fraction(spec.psi0),
        "sample_period": format_fraction(spec.ts),
        "controller": {
            "rho": format_fraction(spec.controller.rho),
            "gains": _exact(design.c),
            "gains_float": _floats(design.c),
            "powers": _exact(design.rho),
            "powers_float": _floats(design.rho),
            "stated_as": _statement(spec.controller.poles),
            "u_min": None if spec.controller.u_min is None else format_fraction(spec.controller.u_min),
            "u_max": None if spec.controller.u_max is None else format_fraction(spec.controller.u_max),
        },
        "observer": {
            "iota": format_fraction(spec.observer.iota),
            "gains": _exact(design.ell),
            "gains_float": _floats(design.ell),
            "powers": _exact(design.varrho),
            "powers_float": _floats(design.varrho),
            "stated_as": _statement(spec.observer.poles),
            "innovation_limit": None if spec.observer.innovation_limit is None else format_fraction(spec.observer.innovation_limit),
            "max_rejects": None if spec.observer.innovation_limit is None else spec.observer.max_rejects,
        },
        "hurwitz": {
            "controller": _certificate(design.hurwitz_controller, design.roots_confirmed_controller),
            "observer": _certificate(design.hurwitz_observer, design.roots_confirmed_observer),
        },
        "conditions": [{"field": c.field, "rule": c.rule, "value": c.value, "holds": c.holds} for c in design.conditions],
        "symbolic": _symbolic(design),
        "codegen": {"scalar": spec.codegen.scalar, "scheme": spec.codegen.scheme},
        "warnings": list(design.warnings),
        "spec_sha256": spec.source_sha256,
    }
