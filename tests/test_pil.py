"""Processor-in-the-loop: the bundled example's controller on QEMU's Cortex-M4F, the plant on the host.

- With one pow for both platforms (written from + − × ÷, tests/test_target_cortex.py's),
  the board's closed loop is the host C's closed loop bit for bit, in float and double:
  nothing but libm can make the two differ (the premise of ``pil_bound``).
- With each platform's own libm, the board's loop is within the bound ``pil_bound``
  derives, and that bound is not vacuous: the board running C with a gain off by 1e-6
  is outside it.
- Every planted fault of tests/mutants.py fails the same rows on the board as on the host.

A short piece of experiment 1 (RUN_S) keeps the cost to a few seconds of CPU. Skipped
where the toolchain or QEMU is missing, unless RFTC_REQUIRE_ARM is set (.ci/run sets it).
"""

from __future__ import annotations

import dataclasses
import os
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLE
from mutants import MUTATIONS, scale_constant, write_mutant
from test_target_cortex import _SHARED_POW

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.designer.targets.cortex_m4f.target import BOARDS
from rftc.verification.checks.pil import board_checks, host_agreement
from rftc.verification.checks.verify import verify_design
from rftc.verification.experiments import experiment_signals, ideal_sensor, paper_experiment, rig_plant
from rftc.verification.harness.build import build_library, law_after_observe
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.pil.board import build_firmware, missing_tools
from rftc.verification.pil.loop import board_closed_loop

BOARD = BOARDS["cortex-m4f"]
MISSING = missing_tools(BOARD)
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        bool(MISSING) and not os.environ.get("RFTC_REQUIRE_ARM"),
        reason=f"needs {', '.join(MISSING)} (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)",
    ),
]  # the board runs are seconds each; the host faults stay in the fast tier
RUN_S = Fraction(1, 10)  # s of experiment 1: 1000 samples at the example's 0.1 ms
FAULT_RUN_S = Fraction(3, 100)  # the planted faults: 300 samples, six verifications


def _design(scalar: str):
    spec = load_spec(EXAMPLE)
    return derive(ideal_sensor(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar))))


def _experiment(design, seconds: Fraction = RUN_S):
    return dataclasses.replace(paper_experiment(design.spec, 1), duration=seconds)


def _with_shared_pow(design, folder: Path) -> Path:
    """The generated C with its pow/powf calls going to the shared pow, defined in NAME.c."""
    files = generate_files(design)
    source = f"{design.name}.c"
    head = "#include <math.h>\n"
    renamed = head + "#include <stdint.h>\n#include <string.h>\n#define pow rftc_pow\n#define powf rftc_powf\n"
    renamed += "static double rftc_pow(double x, double y);\nstatic float rftc_powf(float x, float y);\n"
    shared = _SHARED_POW.replace("double pow(", "double rftc_pow(").replace("float powf(", "float rftc_powf(").replace("(float)pow(", "(float)rftc_pow(")
    files[source] = files[source].replace(head, renamed, 1) + shared.replace("double rftc_pow(", "static double rftc_pow(", 1).replace(
        "float rftc_powf(", "static float rftc_powf(", 1
    )
    folder.mkdir(parents=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def _loops(design, c_dir: Path, tmp_path: Path, host_dir: Path | None = None, board=BOARD):
    """(the board's closed loop of the C in c_dir, the host C's of host_dir or c_dir, plant, signals)."""
    plant, signals = rig_plant(design.spec), experiment_signals(design.spec, _experiment(design))
    firmware = build_firmware(design, board, tmp_path / "fw", c_dir)
    board, _ = board_closed_loop(firmware, plant, signals)
    lib = build_library(host_dir or c_dir, design.name, plant.model, law_after_observe=law_after_observe(design))
    return board, c_closed_loop(lib, plant, signals), plant, signals


def test_the_toolchain_is_there():
    assert MISSING == []


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_the_boards_closed_loop_is_the_host_bit_for_bit_with_one_pow(tmp_path, scalar):
    design = _design(scalar)
    board, host, _, _ = _loops(design, _with_shared_pow(design, tmp_path / "c"), tmp_path)
    assert np.array_equal(board.u, host.u) and np.array_equal(board.x, host.x) and np.array_equal(board.xhat, host.xhat)
    assert np.abs(host.u).max() > 0  # the loop moved


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_with_each_libm_the_closed_loop_is_within_the_derived_bound(tmp_path, scalar):
    design = _design(scalar)
    folder = tmp_path / "c"
    folder.mkdir()
    for name, text in generate_files(design).items():
        (folder / name).write_text(text)
    board, host, plant, signals = _loops(design, folder, tmp_path)
    row = host_agreement(design, plant, signals, board, host, "")
    assert row.passed, row
    # the bound is not vacuous: a gain c1 off by 1e-6 (double; 1e-3 in float, whose own
    # round-off moves the loop by more than 1e-6 does) on the board is outside it
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    for name, text in generate_files(design).items():
        (wrong / name).write_text(scale_constant(text, "PAPER_C1_", 1 + (1e-6 if scalar == "double" else 1e-3)) if name == "paper.c" else text)
    board_wrong, _, _, _ = _loops(design, wrong, tmp_path / "w", host_dir=folder)
    assert not host_agreement(design, plant, signals, board_wrong, host, "").passed


@pytest.mark.parametrize("scalar", ["float", "double"])
def test_the_second_board_closes_the_loop_within_the_bound(tmp_path, scalar):
    """The Cortex-M7 (mps2-an500, double FPU) by its registry entry alone. Its newlib
    (the multilib for a double FPU) has the same pow and powf algorithms as glibc:
    measured 0 deviation in both builds, which this does not require."""
    design = _design(scalar)
    folder = tmp_path / "c"
    folder.mkdir()
    for name, text in generate_files(design).items():
        (folder / name).write_text(text)
    board, host, plant, signals = _loops(design, folder, tmp_path, board=BOARDS["cortex-m7"])
    row = host_agreement(design, plant, signals, board, host, "")
    assert row.passed and np.abs(host.u).max() > 0, row


def test_planted_faults_fail_the_same_rows_on_the_board(tmp_path):
    design = _design("double")
    exp = _experiment(design, FAULT_RUN_S)
    for mutation in MUTATIONS:
        c_dir = write_mutant(design, tmp_path / mutation, mutation)
        report = verify_design(design, c_dir, "mutant", exp, board=(BOARD, board_checks))
        prefix = f"{BOARD.target}: "
        host = {c.name for c in report.checks if not c.passed and not c.name.startswith(prefix)}
        board = {c.name.removeprefix(prefix) for c in report.checks if not c.passed and c.name.startswith(prefix)}
        replays = {name for name in host if name.startswith("replay")}
        assert replays and replays <= board, (mutation, host, board)


def test_verify_target_without_the_toolchain_is_one_line_and_exit_2(monkeypatch, capsys):
    import rftc.verification.pil.board as pil_board

    monkeypatch.setattr(pil_board, "missing_tools", lambda board: ["qemu-system-arm"])
    assert main(["verify", str(EXAMPLE), "--target", "cortex-m4f"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--target" in err and "qemu-system-arm" in err


# verify --target of a multi-joint spec runs on the board now: tests/test_joints_pil.py
