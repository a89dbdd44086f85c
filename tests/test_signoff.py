"""The sign-off facts (verification/pil/signoff.py): the stack walk, and one build measured on the M4F.

The walk is checked on a hand-made graph (the deepest path by hand; recursion and an
indirect call are unbounded). On the board, the float build of the bundled example: the
step's worst-case stack is at least its own frame from -fstack-usage plus powf's prologue
(it calls powf), flash and RAM are positive and RAM holds at least the state, and the
instructions per step are those of a step that calls powf: more than the calibration's
resolution and fewer than CasADi's, whose float build computes every power in software double.
Skipped where the toolchain is missing, unless RFTC_REQUIRE_ARM is set.
"""

from __future__ import annotations

import dataclasses
import os
from fractions import Fraction

import pytest
from conftest import EXAMPLE

from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.designer.targets.cortex_m4f.target import BOARDS
from rftc.verification.experiments import ideal_sensor
from rftc.verification.pil.board import missing_tools
from rftc.verification.pil.signoff import build_facts, call_graph, stack_usage, worst_stack

pytestmark = pytest.mark.slow  # builds and runs on the emulated board

BOARD = BOARDS["cortex-m4f"]
MISSING = missing_tools(BOARD)
arm = pytest.mark.skipif(bool(MISSING) and not os.environ.get("RFTC_REQUIRE_ARM"), reason=f"needs {', '.join(MISSING)}")


def test_worst_stack_is_the_deepest_path_and_unbounded_on_recursion_or_indirect_calls():
    calls = {"step": {"law", "observe"}, "law": {"pow"}, "observe": {"pow", "fabs"}, "pow": {"scalbn"}, "fabs": set(), "scalbn": set()}
    frame = {"step": 16, "law": 8, "observe": 40, "pow": 24, "fabs": 0, "scalbn": 8}
    assert worst_stack("step", calls, frame, set()) == 16 + 40 + 24 + 8
    assert worst_stack("step", {**calls, "scalbn": {"pow"}}, frame, set()) is None
    assert worst_stack("step", calls, frame, {"fabs"}) is None


@arm
def test_the_float_build_on_the_m4f(tmp_path):
    spec = load_spec(EXAMPLE)
    design = derive(ideal_sensor(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar="float"))))
    rftc = build_facts(design, BOARD, tmp_path / "rftc", casadi=False, duration=Fraction(1, 100))
    casadi = build_facts(design, BOARD, tmp_path / "casadi", casadi=True, duration=Fraction(1, 100))
    su = stack_usage(tmp_path / "rftc")
    _, prologue, _ = call_graph(BOARD, tmp_path / "rftc" / "size_main.elf")
    assert "powf" in rftc.libm and rftc.stack_step is not None
    assert rftc.stack_step >= su["paper_step"] + prologue["powf"]
    assert rftc.flash > 0 and rftc.ram >= 4 * (design.N + 3)  # xhat, u, fault, x^_0's low float
    assert 40 < rftc.instructions_mean <= rftc.instructions_max < casadi.instructions_mean
    assert rftc.samples == 100


def test_the_section_and_the_results_entry_carry_every_build():
    import json

    from rftc.reporting.results import dumps
    from rftc.reporting.signoff import signoff_results, signoff_section
    from rftc.verification.pil.signoff import BuildFacts

    rows = [
        BuildFacts("rftc", "float", 3148, 48, 120, 0, 885.9, 920.1, 60000, ("__aeabi_dmul", "powf")),
        BuildFacts("CasADi", "float", 8480, 40, None, 0, 28093.0, 50604.2, 60000, ("pow",)),
    ]
    design = derive(load_spec(EXAMPLE))
    [table] = [b for b in signoff_section(design, BOARD, rows).blocks if b.kind == "table"]
    cells = [[c.text for c in row] for row in table.rows]
    assert cells[0][:8] == ["float", "rftc", "3148", "48", "120", "0", "886", "920"] and cells[0][8] == "powf"
    assert cells[1][4] == "unbounded"
    back = json.loads(dumps({"signoff": signoff_results(BOARD, rows)}))["signoff"]
    assert back["board"] == "mps2-an386" and [b["flash"] for b in back["builds"]] == [3148, 8480] and back["builds"][1]["stack_step"] is None
