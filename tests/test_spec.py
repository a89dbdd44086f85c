"""Every rule of the spec, broken one at a time: the error names the field and the rule."""

from __future__ import annotations

from fractions import Fraction as F

import pytest
from spec_docs import example_doc, minimal_doc

from rftc import SpecError, derive, parse_spec


def _set(doc: dict, dotted: str, value: object) -> dict:
    *parents, key = dotted.split(".")
    node = doc
    for p in parents:
        node = node.setdefault(p, {})
    if value is _DELETE:
        del node[key]
    else:
        node[key] = value
    return doc


_DELETE = object()

BAD = [
    ("name", "2fast", "name: must be a lower-case C identifier"),
    ("name", "static", "name: must not be a C keyword"),
    ("name", "class", "name: must not be a C keyword"),
    ("name", _DELETE, "name: is required"),
    ("plant.order", 0, "plant.order: must be an integer in 1..32"),
    ("plant.order", 2.0, "plant.order: must be an integer"),
    ("plant.input_gain", 0, "plant.input_gain: must not be zero"),
    ("plant.input_gain", "1/x", "plant.input_gain: must be a decimal or a fraction"),
    ("plant.mass", 1, "plant.mass: is not a known key"),
    ("disturbance.order", -1, "disturbance.order: must be an integer"),
    ("controller.rho", "11/10", "controller.rho: must lie in (0, 1]"),
    ("controller.rho", 0, "controller.rho: must lie in (0, 1]"),
    ("observer.iota", "-1/5", "observer.iota: must lie in (-1/5, 0]"),
    ("observer.iota", "1/15", "observer.iota: must lie in (-1/5, 0]"),
    ("observer.iota", "-1/7", "observer.iota: must be -p/q with p even and q odd"),
    ("controller.poles", [-1], "controller.poles: must list exactly 2 poles"),
    ("controller.poles", [-1, 1], "controller.poles: every pole must have a negative real part"),
    ("controller.poles", ["-1+2j", "-1+2j"], "controller.poles: complex poles must come in conjugate pairs"),
    ("controller.poles", ["2j", "-2j"], "controller.poles: every pole must have a negative real part"),
    ("controller.poles", {"bandwidth": 0}, "controller.poles.bandwidth: must be > 0"),
    ("controller.poles", {"bandwidth": 5, "damping": -1}, "controller.poles.damping: must be > 0"),
    ("controller.poles", {"bandwith": 5}, "controller.poles.bandwidth: is required (found 'bandwith'"),
    ("controller.poles", "fast", "controller.poles: must be a list of poles or a table"),
    ("controller.gains", [1, 2], "controller.poles: give exactly one of poles"),
    ("controller.u_max", -5, None),  # with u_min below: checked separately
    ("observer.poles", [-1, -1, -1, -1], "observer.poles: must list exactly 5 poles"),
    ("sampling.period", 0, "sampling.period: must be > 0"),
    ("sampling", _DELETE, "sampling: is required"),
    ("codegen", {"scalar": "half"}, "codegen.scalar: must be one of double, float"),
    ("codegen", {"scheme": "rk45"}, "codegen.scheme: must be one of euler, rk4"),
    ("rig.sensor", {"kind": "encoder"}, "rig.sensor.bits: is required"),
    ("rig.load", {"torque": 1, "start": 3, "stop": 2}, "rig.load.stop: must be later"),
    ("extra", {}, "extra: is not a known key"),
]


@pytest.mark.parametrize(("field", "value", "message"), [b for b in BAD if b[2]])
def test_each_rule_names_its_field(field, value, message):
    doc = _set(example_doc(), field, value)
    with pytest.raises(SpecError) as err:
        parse_spec(doc)
    assert str(err.value).startswith(message), str(err.value)
    assert "\n" not in str(err.value)


def test_saturation_bounds_must_be_ordered():
    doc = _set(_set(minimal_doc(), "controller.u_min", 5), "controller.u_max", -5)
    with pytest.raises(SpecError, match=r"^controller\.u_max: must be greater"):
        parse_spec(doc)


def test_linear_limit_and_classic_eso_are_accepted():
    doc = _set(_set(minimal_doc(2, 1), "controller.rho", 1), "observer.iota", 0)
    design = derive(parse_spec(doc))
    assert design.is_linear and design.m == 1 and design.certified


def test_gains_form_that_is_not_hurwitz_derives_but_is_not_certified():
    doc = minimal_doc(2, 3)
    del doc["controller"]["poles"]
    doc["controller"]["gains"] = [1, -1]  # s^2 - s + 1
    design = derive(parse_spec(doc))
    assert not design.hurwitz_controller.hurwitz and not design.certified


def test_stated_poles_are_confirmed_as_roots():
    doc = minimal_doc(2, 3)
    doc["controller"]["poles"] = ["-3+4j", "-3-4j"]
    doc["observer"]["poles"] = [-1, -2, -2, "-1.5+0.5j", "-1.5-0.5j"]
    design = derive(parse_spec(doc))
    assert design.c == (25, 6)  # (s+3)^2 + 16
    assert design.roots_confirmed_controller and design.roots_confirmed_observer


def test_float_toml_values_read_as_their_decimal():
    doc = minimal_doc()
    doc["sampling"]["period"] = 1e-4
    assert parse_spec(doc).ts == F(1, 10000)


def test_controller_gains_are_read_as_c1_to_cn_as_printed():
    """README: gains = [3600, 120] is c_1 = 3600 (the constant term), c_2 = 120; p_c = s^2 + 120 s + 3600."""
    doc = minimal_doc(2, 3)
    doc["controller"] = {"rho": "9/10", "gains": [3600, 120]}
    doc["observer"]["gains"] = [600, 144000, 17280000, 1036800000, 24883200000]
    del doc["observer"]["poles"]
    design = derive(parse_spec(doc))
    assert design.c == (F(3600), F(120))
    assert design.ell[0] == F(600)  # the observer lists l_1 (of s^(N-1)) first
    assert design.hurwitz_controller.first_column == (F(1), F(120), F(3600))  # Routh of s^2 + 120 s + 3600, by hand


def test_codegen_pow_is_libm_or_exp2log2():
    from spec_docs import example_doc

    doc = example_doc()
    assert parse_spec(doc).codegen.pow == "libm"  # the default
    doc["codegen"]["pow"] = "exp2log2"
    assert parse_spec(doc).codegen.pow == "exp2log2"
    doc["codegen"]["pow"] = "fast"
    with pytest.raises(SpecError, match=r"codegen\.pow: must be one of libm, exp2log2"):
        parse_spec(doc)
