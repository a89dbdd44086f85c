"""The user documentation cannot drift from the code: docs/cli.md is the argument parser's
(a golden file, rewritten by ``--update-golden`` or ``python tests/cli_page.py``), and every
key the spec parser accepts is on docs/spec.md.

The keys are found by running the parser, not by reading its source: the strict table
reader (``designer/table.py``) is watched while specs that reach every section are parsed
(the three examples, every rig kind, every sensor kind, gains instead of poles, the
outlier limit, a joint's overrides), and every key it looks up is recorded. A key the
parser learns later is looked up by these specs too as soon as it sits in a section they
reach, and then the test names it until the spec page states it.
"""

from __future__ import annotations

import copy
import difflib
import re
import tomllib
from pathlib import Path

import pytest
from cli_page import PAGE, page
from joint_docs import BASE as JOINTS_BASE
from spec_docs import example_doc, minimal_doc

from rftc.designer import table as table_module
from rftc.designer.joints import load_any_spec, parse_joints_spec
from rftc.designer.spec.model import parse_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC_PAGE = ROOT / "docs" / "spec.md"


def test_the_readmes_two_commands_are_what_ci_runs():
    blocks = re.findall(r"```sh\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    main_job, tests = blocks[0].strip(), blocks[1].strip()
    assert "rftc build examples/paper-manipulator.toml" in main_job and tests.endswith(".venv/bin/pytest -q")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert main_job in ci and tests in ci
    assert ci.index(main_job) < ci.index(tests)


def test_the_cli_page_is_the_parsers(update_golden):
    want = page()
    if update_golden:
        PAGE.write_text(want)
    have = PAGE.read_text()
    if have != want:
        diff = "".join(difflib.unified_diff(have.splitlines(True), want.splitlines(True), "docs/cli.md", "from the parser", n=1))
        pytest.fail(f"docs/cli.md is stale (rewrite it: python tests/cli_page.py, or pytest --update-golden):\n{diff[:4000]}")


def test_the_cli_page_names_every_option_of_every_command(monkeypatch):
    """A second reading of the parser than the page's writer: argparse's own --help."""
    from rftc.cli import build_parser

    monkeypatch.setenv("COLUMNS", "10000")  # no wrapping: textwrap would break --long-options at their hyphens

    text = PAGE.read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, child in sub.choices.items():
        section = text.split(f"## rftc {name}\n", 1)[1].split("\n## ", 1)[0]
        for option in set(re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", child.format_help())) - {"-h", "--help"}:
            assert f"`{option}`" in section, (name, option)


def _spec_documents() -> list[tuple[str, dict]]:
    """Specs that between them reach every section and branch of the spec parser."""
    docs = [(p.name, tomllib.loads(p.read_text())) for p in sorted((ROOT / "examples").glob("*.toml"))]
    paper = example_doc()
    gains = copy.deepcopy(paper)
    gains["controller"].pop("poles")
    gains["controller"]["gains"] = [3600, 120]
    gains["observer"].pop("poles")
    gains["observer"]["gains"] = [600, 144000, 17280000, 1036800000, 24883200000]
    gains["observer"]["innovation_limit"] = "0.01"
    gains["observer"]["max_rejects"] = 5
    gains["observer"]["relax_parity"] = False
    gains["codegen"] = {"scalar": "float", "scheme": "rk4", "pow": "exp2log2", "tunable": []}
    docs.append(("gains", gains))
    peer = copy.deepcopy(paper)
    peer["comparison"] = {
        "kind": "tuned-linear",
        "disturbance_order": 2,
        "controller": {"poles": {"bandwidth": "152", "damping": "0.93"}},
        "observer": {"poles": {"bandwidth": "437", "damping": "0.77"}},
    }
    docs.append(("comparison", peer))
    for kind, sensor in (
        ("encoder", {"kind": "encoder", "bits": 14, "offset": "0.5", "sigma": "1e-5", "seed": 3, "delay": 1}),
        ("noise", {"kind": "noise", "sigma": "1e-4", "seed": 1, "delay": 2}),
    ):
        d = copy.deepcopy(paper)
        d["rig"]["sensor"] = sensor
        docs.append((f"sensor {kind}", d))
    chain = minimal_doc(2, 2)
    chain["rig"] = {
        "kind": "chain",
        "input_gain_ratio": "5/4",
        "disturbance": {"polynomial": [1, "-0.8"], "sinusoids": [{"amplitude": 1, "frequency": 2, "phase": 0}]},
        "reference": {"amplitude": "1/2", "frequency": 1},
        "duration": 4,
        "load": {"value": 1, "start": 2, "stop": 3},
        "sensor": {"kind": "ideal", "delay": 0},
    }
    docs.append(("chain", chain))
    joints = copy.deepcopy(JOINTS_BASE)
    joints["joint"] = {
        "1": {
            "controller": {"poles": {"bandwidth": 40}, "rho": "7/10"},
            "observer": {"iota": "-2/15", "gains": [600, 144000, 17280000, 1036800000, 24883200000]},
            "disturbance": {"order": 3},
        }
    }
    docs.append(("joints", joints))
    return docs


def accepted_keys() -> set[str]:
    """Every dotted key the spec parser looks up in the specs above, with array indices
    written ``[j]`` (a joint) or ``[k]`` and a joint override's index ``<j>``."""
    seen: set[str] = set()
    table = table_module.Table
    originals = {name: getattr(table, name) for name in ("raw", "number", "has")}

    def watched(name):
        def method(self, key, *args, **kwargs):
            seen.add(self.field(key))
            return originals[name](self, key, *args, **kwargs)

        return method

    with pytest.MonkeyPatch.context() as patch:
        for name in originals:
            patch.setattr(table, name, watched(name))
        for label, doc in _spec_documents():
            if "joints" in doc.get("plant", {}):
                parse_joints_spec(doc)
            else:
                parse_spec(doc)
            assert label  # every document parses: a spec the parser refuses reaches nothing
        for path in sorted((ROOT / "examples").glob("*.toml")):
            load_any_spec(str(path))
    keys = set()
    for key in seen:
        key = re.sub(r"joints\[\d+\]", "joints[j]", key)
        key = re.sub(r"\[\d+\]", "[k]", key)
        key = re.sub(r"^joint\.\d+", "joint.<j>", key)
        keys.add(key)
    return keys


def documented(keys: set[str], text: str) -> set[str]:
    """The keys among ``keys`` that the page shows as code: `key`, `[key]` or `[[key]]`."""
    spans = set(re.findall(r"`([^`\n]+)`", text))
    return {k for k in keys if k in spans or f"[{k}]" in spans or f"[[{k}]]" in spans}


def test_every_key_the_spec_parser_accepts_is_on_the_spec_page():
    keys = accepted_keys()
    # the watch sees the sections it must: a rig kind's, a sensor's, a joint's override
    assert {"rig.link_mass", "rig.joints[j].armature", "rig.input_gain_ratio", "rig.sensor.bits", "observer.gains", "joint.<j>.observer"} <= keys
    missing = sorted(keys - documented(keys, SPEC_PAGE.read_text()))
    assert not missing, f"docs/spec.md does not state these spec keys: {missing}"


def test_the_spec_page_check_names_a_key_the_page_leaves_out():
    keys = accepted_keys()
    text = SPEC_PAGE.read_text()
    assert "rig.sensor.bits" in documented(keys, text)
    cut = text.replace("`rig.sensor.bits`", "bits")
    assert "rig.sensor.bits" not in documented(keys, cut)
