"""Malformed specs through the CLI entry point: exit 2, one line, never a traceback.

Every mutation below breaks a rule by construction (a required key gone, a key that no
table knows, a value of the wrong type or out of its range, a non-number, a wrong pole
count, an unstable pole, broken TOML, bytes that are not UTF-8), so exit 2 is the only
right answer. Every listed fault is tried once at every field it applies to, then 300
random draws combine them with random text, cuts and bytes.
"""

from __future__ import annotations

import contextlib
import io
import string
import tempfile
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from spec_docs import EXAMPLE, example_doc

from rftc.cli import main

REQUIRED = [
    "name",
    "plant",
    "plant.order",
    "plant.input_gain",
    "disturbance",
    "disturbance.order",
    "controller",
    "controller.rho",
    "controller.poles",
    "observer",
    "observer.iota",
    "observer.poles",
    "sampling",
    "sampling.period",
    "rig.link_mass",
    "rig.duration",
    "rig.reference",
    "rig.reference.amplitude_deg",
    "controller.poles.bandwidth",
]
NUMERIC = [
    "plant.input_gain",
    "controller.rho",
    "observer.iota",
    "sampling.period",
    "rig.link_mass",
    "rig.viscous",
    "rig.duration",
    "controller.poles.bandwidth",
    "observer.poles.damping",
]
TABLES = ["", "plant", "disturbance", "controller", "observer", "sampling", "codegen", "rig", "rig.reference"]
OUT_OF_RANGE = {
    "controller.rho": ["11/10", "0", "-1/2", 2],
    "observer.iota": ["1/15", "-1/5", "-1/3", "-1/7", "-3/15", "-1"],
    "plant.order": [0, -1, 33, 100],
    "disturbance.order": [0, -2, 31],
    "sampling.period": [0, "-1e-4"],
    "plant.input_gain": [0, "0/5"],
    "controller.poles.bandwidth": [0, -60],
    "observer.poles.kappa": [0, "-1/2"],
    "rig.link_mass": [0, -1],
}
_NOT_A_NUMBER = st.one_of(
    st.text(alphabet=string.ascii_letters.replace("e", "").replace("E", "").replace("j", "").replace("J", "") + " _()'\"", min_size=1),
    st.sampled_from(["1/0", "__import__('os').system('true')", "nan", "inf", "1e", "--1", "0x10", "1,5", "1/2/3", "exp(1)", "1e999999"]),
)
_WRONG_TYPE = st.one_of(st.booleans(), st.lists(st.integers(), max_size=3), st.dictionaries(st.sampled_from("ab"), st.integers(), max_size=2))


def _put(doc: dict, dotted: str, value: object) -> None:
    *parents, key = dotted.split(".")
    node = doc
    for p in parents:
        node = node[p]
    node[key] = value


def _delete(doc: dict, dotted: str) -> None:
    *parents, key = dotted.split(".")
    node = doc
    for p in parents:
        node = node[p]
    del node[key]


def _mutated(kind: str, field: str = "", value: object = None) -> bytes:
    """The example spec broken one way: ``kind`` as below, at ``field``, with ``value``."""
    doc = example_doc()
    if kind == "delete":
        _delete(doc, field)
    elif kind == "unknown":
        node = doc
        for p in filter(None, field.split(".")):
            node = node[p]
        node[f"zz_{value}"] = 1
    elif kind in ("nan", "type", "range", "name"):
        _put(doc, field, value)
    elif kind == "count":
        _put(doc, f"{field}.poles", [-1] * int(value))
    elif kind == "unstable":
        degree = {"controller": 2, "observer": 5}[field]
        poles = [-1] * (degree - 1) + [value]
        if isinstance(value, str) and value.endswith("j"):
            poles = [-1] * (degree - 2) + [value, value.replace("+", "-") if "+" in value else "-" + value]
        _put(doc, f"{field}.poles", poles)
    elif kind == "toml":
        text = EXAMPLE.read_text()
        cut = int(value) % (len(text) + 1)
        return (text[:cut] + '\nname = "dup"\nname = "dup"\n' + text[cut:]).encode()
    elif kind == "bytes":
        return b"\xff\xfe" + bytes(value)
    return tomli_w.dumps(doc).encode()


NOT_A_NUMBER = ["1/0", "__import__('os').system('true')", "nan", "inf", "1e", "--1", "0x10", "1,5", "1/2/3", "exp(1)", "1e999999"]
WRONG_TYPES = [True, [1, 2], {"a": 1}]
NAMES = ["", "1abc", "a-b", "static", "int", "_x", "a b", "é", "x" * 41]
DEGREES = {"controller": 2, "observer": 5}

#: Every listed fault once, at every field it applies to: what the random draws below
#: would reach only by chance in a few hundred examples.
EVERY_LISTED = (
    [("delete", f, None) for f in REQUIRED]
    + [("unknown", f, "x") for f in TABLES]
    + [("nan", f, v) for f in NUMERIC for v in NOT_A_NUMBER]
    + [("type", f, v) for f in NUMERIC + ["plant.order", "name", "codegen.scalar"] for v in WRONG_TYPES]
    + [("range", f, v) for f, values in sorted(OUT_OF_RANGE.items()) for v in values]
    + [("count", s, k) for s, d in DEGREES.items() for k in range(10) if k != d]
    + [("unstable", s, v) for s in DEGREES for v in (0, 1, "0.5", "1+2j", "2j")]
    + [("name", "name", v) for v in NAMES]
    + [("toml", "", cut) for cut in (0, 1, 200, 10**6)]
    + [("bytes", "", b"")]
)


@st.composite
def malformed(draw) -> bytes:
    kind = draw(st.sampled_from(["delete", "unknown", "nan", "type", "range", "count", "unstable", "toml", "bytes", "name"]))
    if kind == "delete":
        return _mutated(kind, draw(st.sampled_from(REQUIRED)))
    if kind == "unknown":
        return _mutated(kind, draw(st.sampled_from(TABLES)), draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8)))
    if kind == "nan":
        return _mutated(kind, draw(st.sampled_from(NUMERIC)), draw(_NOT_A_NUMBER))
    if kind == "type":
        return _mutated(kind, draw(st.sampled_from(NUMERIC + ["plant.order", "name", "codegen.scalar"])), draw(_WRONG_TYPE))
    if kind == "range":
        field = draw(st.sampled_from(sorted(OUT_OF_RANGE)))
        return _mutated(kind, field, draw(st.sampled_from(OUT_OF_RANGE[field])))
    if kind in ("count", "unstable"):
        section = draw(st.sampled_from(sorted(DEGREES)))
        if kind == "count":
            return _mutated(kind, section, draw(st.integers(0, 9).filter(lambda k: k != DEGREES[section])))
        return _mutated(kind, section, draw(st.sampled_from([0, 1, "0.5", "1+2j", "2j"])))
    if kind == "name":
        return _mutated(kind, "name", draw(st.sampled_from(NAMES)))
    if kind == "toml":
        return _mutated(kind, "", draw(st.integers(0, len(EXAMPLE.read_text()))))
    return _mutated(kind, "", draw(st.binary(max_size=40)))


def _exits_2_with_one_line(blob: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "spec.toml"
        path.write_bytes(blob)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["design", str(path)])
    message = err.getvalue()
    assert code == 2, message
    assert message.count("\n") == 1 and message.startswith("rftc design: "), message
    assert "Traceback" not in message and out.getvalue() == ""


def test_every_listed_fault_exits_2_with_one_line():
    assert len(EVERY_LISTED) > 200
    for kind, field, value in EVERY_LISTED:
        blob = _mutated(kind, field, value)
        assert blob != tomli_w.dumps(example_doc()).encode(), (kind, field, value)
        _exits_2_with_one_line(blob)


# 300 random combinations on top of the list (random text where the list has samples, any
# cut of the TOML, any bytes): 1000 drew the same few hundred faults again at three times the cost.
@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(malformed())
def test_malformed_specs_exit_2_with_one_line(blob):
    _exits_2_with_one_line(blob)


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["design", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err
