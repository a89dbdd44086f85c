"""``rftc verify --target cortex-m4f|cortex-m7`` for J joints (issue 22 item 3): the
multi-joint C on QEMU's board, its one-sample and free-running replays against the
reference. Before, ``--target`` was exit 2 for a multi-joint spec."""

from __future__ import annotations

import shutil
from functools import lru_cache
from pathlib import Path

import pytest

from rftc.designer.codegen import generate_files
from rftc.designer.targets.cortex_m4f.target import BOARDS
from rftc.pipeline import certified_any
from rftc.verification.checks.verify import verify_joints_design
from rftc.verification.experiments import ideal_plant, rig_references

ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"
pytestmark = pytest.mark.skipif(
    not all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm")), reason="needs arm-none-eabi-gcc and qemu-system-arm"
)
ROWS = (
    "cortex-m4f: replay tau, one sample",
    "cortex-m4f: replay x^, one sample",
    "cortex-m4f: replay free-running tau, x^",
    "cortex-m4f: instructions per step",
)


@lru_cache(maxsize=1)
def _setup():
    design = certified_any(str(ARM))
    return design, rig_references(design, 1200), ideal_plant(design)


def _board_rows(mutate=None):
    design, r, plant = _setup()
    files = {k: v for k, v in generate_files(design).items() if isinstance(v, str)}
    if mutate is not None:
        files["arm.c"] = mutate(files["arm.c"])
    report = verify_joints_design(design, files, r, None, plant, time_limit=120, board=BOARDS["cortex-m4f"])
    return {c.name: c for c in report.checks}


@pytest.mark.slow
def test_the_board_replays_the_reference():
    rows = _board_rows()
    assert all(name in rows for name in ROWS)
    assert all(c.passed for c in rows.values()), [c for c in rows.values() if not c.passed]
    assert rows[ROWS[-1]].value > 1000  # instructions of a step on the M4F (information)


def _only_on_the_board(text: str) -> str:
    # c_1 of joint 0 off by 1e-6 in the board's build alone: every host row passes
    marker = "#define ARM_J0_C1_ ((arm_real)3600.0)\n"
    plant = "#ifdef __arm__\n#undef ARM_J0_C1_\n#define ARM_J0_C1_ ((arm_real)3600.0036)\n#endif\n"
    assert marker in text
    return text.replace(marker, marker + plant, 1)


@pytest.mark.slow
def test_c_that_is_wrong_on_the_board_alone_fails_the_board_rows():
    rows = _board_rows(_only_on_the_board)
    host = [c for name, c in rows.items() if not name.startswith("cortex-m4f:")]
    assert all(c.passed for c in host), [c for c in host if not c.passed]
    assert not rows[ROWS[0]].passed
