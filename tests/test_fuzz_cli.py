"""1000+ malformed specs through the CLI entry point: exit 2, one line, never a traceback.

Every mutation below breaks a rule by construction (a required key gone, a key that no
table knows, a value of the wrong type or out of its range, a non-number, a wrong pole
count, an unstable pole, broken TOML, bytes that are not UTF-8), so exit 2 is the only
right answer.
"""

from __future__ import annotations

import contextlib
import io
import string
import tempfile
from pathlib import Path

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


@st.composite
def malformed(draw) -> bytes:
    doc = example_doc()
    kind = draw(st.sampled_from(["delete", "unknown", "nan", "type", "range", "count", "unstable", "toml", "bytes", "name"]))
    if kind == "delete":
        _delete(doc, draw(st.sampled_from(REQUIRED)))
    elif kind == "unknown":
        where = draw(st.sampled_from(TABLES))
        key = "zz_" + draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8))
        node = doc
        for p in filter(None, where.split(".")):
            node = node[p]
        node[key] = draw(st.integers())
    elif kind == "nan":
        _put(doc, draw(st.sampled_from(NUMERIC)), draw(_NOT_A_NUMBER))
    elif kind == "type":
        _put(doc, draw(st.sampled_from(NUMERIC + ["plant.order", "name", "codegen.scalar"])), draw(_WRONG_TYPE))
    elif kind == "range":
        field = draw(st.sampled_from(sorted(OUT_OF_RANGE)))
        _put(doc, field, draw(st.sampled_from(OUT_OF_RANGE[field])))
    elif kind == "count":
        section, degree = draw(st.sampled_from([("controller", 2), ("observer", 5)]))
        count = draw(st.integers(0, 9).filter(lambda k: k != degree))
        _put(doc, f"{section}.poles", [-1] * count)
    elif kind == "unstable":
        section, degree = draw(st.sampled_from([("controller", 2), ("observer", 5)]))
        bad = draw(st.sampled_from([0, 1, "0.5", "1+2j", "2j"]))
        poles = [-1] * (degree - 1) + [bad]
        if isinstance(bad, str) and bad.endswith("j"):
            poles = [-1] * (degree - 2) + [bad, bad.replace("+", "-") if "+" in bad else "-" + bad]
        _put(doc, f"{section}.poles", poles)
    elif kind == "name":
        _put(doc, "name", draw(st.sampled_from(["", "1abc", "a-b", "static", "int", "_x", "a b", "é", "x" * 41])))
    if kind == "toml":
        text = EXAMPLE.read_text()
        cut = draw(st.integers(0, len(text)))
        return (text[:cut] + '\nname = "dup"\nname = "dup"\n' + text[cut:]).encode()
    if kind == "bytes":
        return b"\xff\xfe" + draw(st.binary(max_size=40))
    return tomli_w.dumps(doc).encode()


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(malformed())
def test_malformed_specs_exit_2_with_one_line(blob):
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


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["design", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err
