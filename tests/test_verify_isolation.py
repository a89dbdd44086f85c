"""``rftc verify`` survives the C it runs: a crash, abort, exit or endless loop in the C
under test is exit 1 with one line naming the check and the reason, and a ``math.h``
beside that C cannot replace the system header (issue 14, item 3).

rftc runs as a separate process here: before the C ran in a child, a NULL write ended
rftc (or its pool) with a signal and an endless loop hung it, which an in-process call
would turn into a dead or hung test worker.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from cli_process import RFTC
from conftest import EXAMPLE
from hang_guard import HANG_S
from mutants import CRASHES, constructor, write_mutant

from rftc.cli import main
from rftc.designer.design import derive
from rftc.designer.errors import CheckFailed
from rftc.designer.spec import load_spec
from rftc.verification.c_child import run_in_child

#: far beyond a verify of the example (~2 s), even under load: only a hang reaches it
HANG = HANG_S


@pytest.fixture(scope="module")
def design():
    return derive(load_spec(EXAMPLE))


def _verify(argv: list[str]) -> subprocess.CompletedProcess[str]:
    """``rftc verify ARGV`` in its own session, killed whole (pool workers too) on a hang."""
    proc = subprocess.Popen([*RFTC, "verify", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=HANG)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"rftc verify {argv} still ran after {HANG:g} s")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _processes_naming(text: str) -> list[int]:
    """Processes whose command line holds ``text``: a forked child keeps its parent's."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


#: mutation -> (the check that first calls the planted code, the reason rftc must give)
EXPECTED = {
    "null_write": ("replay", "the C was killed by SIGSEGV"),
    "abort": ("replay", "the C was killed by SIGABRT"),
    "endless_loop": ("replay", "the C did not finish within the time limit of 1 s"),
    "exit": ("replay", "the C ended the process with exit status 3"),
    "abort_on_load": ("load", "the C was killed by SIGABRT"),
}


@pytest.mark.parametrize("mutation", sorted(CRASHES))
def test_c_that_takes_its_process_down_is_exit_1_with_one_line(mutation, design, tmp_path):
    c_dir = write_mutant(design, tmp_path / f"c-{mutation}", mutation)
    limit = ["--time-limit", "1"] if mutation == "endless_loop" else []
    done = _verify([str(EXAMPLE), "--c-dir", str(c_dir), *limit])
    check, reason = EXPECTED[mutation]
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"rftc verify: paper: check '{check}' failed: {reason}"), done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert _processes_naming(str(c_dir)) == []  # no child left running the C


@pytest.mark.slow
def test_a_math_h_beside_the_c_does_not_replace_the_system_header(design, tmp_path):
    c_dir = write_mutant(design, tmp_path / "c", None)
    (c_dir / "math.h").write_text('#error "the math.h of the C folder was included instead of the system header"\n')
    done = _verify([str(EXAMPLE), "--c-dir", str(c_dir)])
    assert done.returncode == 0, done.stderr
    assert "FAIL" not in done.stdout and done.stderr == ""


@pytest.mark.slow
def test_what_the_c_prints_goes_to_stderr_not_into_the_table(design, tmp_path):
    c_dir = write_mutant(design, tmp_path / "c", None)
    source = c_dir / f"{design.name}.c"
    source.write_text(constructor(source.read_text(), 'puts("printed by the C under test"); fflush(stdout);'))
    done = _verify([str(EXAMPLE), "--c-dir", str(c_dir)])
    assert done.returncode == 0, done.stderr
    assert "printed by the C under test" not in done.stdout
    assert "printed by the C under test" in done.stderr


def test_the_generated_c_includes_its_own_header_with_quotes(design):
    """-iquote finds only quoted includes: the generated C must name its header so."""
    from rftc.designer.codegen import generate_files

    for d in (design, design.baseline()):
        files = generate_files(d)
        for name in (f"{d.name}.c", "example_main.c"):
            assert f'#include "{d.name}.h"' in files[name]
            assert f"#include <{d.name}.h>" not in files[name]


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon", ""])
def test_a_bad_time_limit_is_exit_2_naming_the_flag(value, capsys):
    assert main(["verify", str(EXAMPLE), "--time-limit", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rftc verify: --time-limit: must be a positive number of seconds"), err


# run_in_child itself, without a compiler: what comes back, and what a child's end becomes.


def test_a_result_of_megabytes_comes_back_whole():
    big = np.random.default_rng(1).standard_normal(2_000_000)  # 16 MB, far beyond a pipe's buffer
    back = run_in_child("t", 60, lambda: big * 2)
    assert np.array_equal(back, big * 2)


def test_an_exception_in_the_child_is_raised_here():
    def fails() -> None:
        raise CheckFailed("paper_run is missing from the C")

    with pytest.raises(CheckFailed, match="paper_run is missing from the C"):
        run_in_child("t", 60, fails)


def test_a_signal_or_an_exit_in_the_child_names_it():
    with pytest.raises(CheckFailed, match=r"^x: check 'replay' failed: the C was killed by SIGSEGV \(Segmentation fault\)$"):
        run_in_child("x: check 'replay'", 60, lambda: os.kill(os.getpid(), signal.SIGSEGV))
    with pytest.raises(CheckFailed, match="exit status 7"):
        run_in_child("t", 60, lambda: os._exit(7))


def test_a_child_past_its_time_is_killed_with_what_it_started(tmp_path):
    marker = f"rftc-test-{os.getpid()}-{time.monotonic_ns()}"

    def starts_and_hangs() -> None:
        subprocess.Popen(["sh", "-c", f"sleep 300 # {marker}"])
        time.sleep(300)

    start = time.monotonic()
    with pytest.raises(CheckFailed, match="did not finish within the time limit of 0.5 s"):
        run_in_child("t", 0.5, starts_and_hangs)
    assert time.monotonic() - start < 30
    deadline = time.monotonic() + 5  # SIGKILL is delivered at once; the kernel may take a moment to reap
    while _processes_naming(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _processes_naming(marker) == []


ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"


@pytest.mark.parametrize(
    ("statement", "reason"),
    [
        ("*(volatile int *)0 = 0;", "the C was killed by SIGSEGV"),
        pytest.param("for (;;) {}", "the C did not finish within the time limit", marks=pytest.mark.slow),  # waits out its limit
    ],
)
def test_a_multi_joint_c_that_crashes_or_hangs_is_exit_1_with_one_line(tmp_path, statement, reason):
    c_dir = tmp_path / "c"
    assert main(["generate", str(ARM), "-o", str(c_dir)]) == 0
    source = c_dir / "arm.c"
    text = source.read_text()
    entry = "void arm_step(arm_state *s, const arm_real y[ARM_J], const arm_real r[ARM_J * (ARM_N + 1)], arm_real tau[ARM_J])\n{\n"
    assert entry in text
    source.write_text(text.replace(entry, entry + f"    {statement}\n", 1))
    limit = ["--time-limit", "20"] if "for" in statement else []
    done = _verify([str(ARM), "--c-dir", str(c_dir), *limit])
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"rftc verify: arm: check 'closed loop' failed: {reason}"), done.stderr
    assert "Traceback" not in done.stderr + done.stdout
