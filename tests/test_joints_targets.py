"""The other targets for J joints (issue 22 item 3): the Cortex-M boards take the
multi-joint C99 (cross-compiled warning-free, the example run on QEMU's board tracks as
the host build does); a target without a multi-joint form is exit 2 naming those there are.
Before, every target but c99 was exit 2 for a multi-joint spec."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from c_harness import STRICT, run

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.targets import get_joint_target
from rftc.designer.targets.c99 import EXTRA_WARNINGS
from rftc.designer.targets.cortex_m4f import BOARDS, CFLAGS
from rftc.pipeline import certified_any
from rftc.verification.files import write_tree

ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))


def _errors(out: str) -> list[float]:
    return [float(line.rsplit("=", 1)[1]) for line in out.splitlines() if "max |q - r|" in line]


def test_the_boards_carry_the_multi_joint_c_unchanged():
    design = certified_any(str(ARM))
    c99 = generate_files(design)
    for board in BOARDS:
        files = generate_files(design, board)
        assert set(files) == {"arm.h", "arm.c", "example_main.c", "startup.c", BOARDS[board].linker_script, "Makefile"}
        for name in ("arm.h", "arm.c", "example_main.c"):
            # the same C but the banner's template line
            strip = lambda t: re.sub(r"template [^ \n]+", "", t)  # noqa: E731
            assert strip(files[name]) == strip(c99[name]), (board, name)


@pytest.mark.skipif(not HAVE_ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
@pytest.mark.parametrize("board", sorted(BOARDS))
def test_cross_compiles_warning_free(tmp_path, board):
    design = certified_any(str(ARM))
    write_tree(tmp_path, generate_files(design, board))
    flags = [*BOARDS[board].cpu_flags, *CFLAGS, *EXTRA_WARNINGS, "-Werror"]
    run(["arm-none-eabi-gcc", *flags, "-c", "arm.c", "-o", "arm.o"], cwd=tmp_path)
    run(["make", "example.elf", f"CFLAGS={' '.join(CFLAGS[:2])}"], cwd=tmp_path)


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
def test_the_example_on_the_cortex_m4f_board_tracks_as_on_the_host(tmp_path):
    design = certified_any(str(ARM))
    write_tree(tmp_path / "board", generate_files(design, "cortex-m4f"))
    out = subprocess.run(["make", "run-example"], cwd=tmp_path / "board", capture_output=True, text=True, timeout=600, check=True).stdout
    write_tree(tmp_path / "host", generate_files(design))
    run(["gcc", *STRICT, "example_main.c", "arm.c", "-o", "ex", "-lm"], cwd=tmp_path / "host")
    host = run(["./ex"], cwd=tmp_path / "host")
    board, here = _errors(out), _errors(host)
    assert len(board) == 2 and board == pytest.approx(here, rel=1e-2) and max(board) < 1e-3, (out, host)
    assert "faults 0" in out


@pytest.mark.parametrize("target", ["fmu"])
def test_a_target_without_a_multi_joint_form_is_exit_2(tmp_path, capsys, target):
    assert main(["generate", str(ARM), "-o", str(tmp_path / "out"), "--target", target]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "multi-joint designs (plant.joints) are generated for c99, cortex-m4f, cortex-m7" in err
    assert not (tmp_path / "out").exists()
    assert get_joint_target("c99").templates == "c99"
