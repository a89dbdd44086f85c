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
import sys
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
from rftc.designer.spec.model import load_spec
from rftc.verification.harness.child import WALL_FACTOR, WALL_MIN_SECONDS, cpu_seconds, run_in_child, wall_backstop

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
    "endless_loop": ("replay", "the C used more than its CPU time limit of 1 s and was stopped"),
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


def _gone(marker: str) -> bool:
    """Whether no process names ``marker`` (SIGKILL is delivered at once; the kernel may take
    a moment to reap: a guard against a hang, not a measure of speed)."""
    deadline = time.monotonic() + HANG
    while _processes_naming(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    return _processes_naming(marker) == []


def _spin() -> None:
    while True:
        pass


def test_a_child_past_its_cpu_time_is_killed_with_what_it_started():
    marker = f"rftc-test-{os.getpid()}-{time.monotonic_ns()}"

    def starts_and_spins() -> None:
        subprocess.Popen(["sh", "-c", f"sleep 300 # {marker}"])
        _spin()

    # the wall-clock limit is far away: only the CPU limit can stop the spin in time
    with pytest.raises(CheckFailed, match=r"^t failed: the C used more than its CPU time limit of 0.5 s and was stopped \(--time-limit sets it\)$"):
        run_in_child("t", 0.5, starts_and_spins, wall=HANG)
    assert _gone(marker)


def test_a_child_that_sleeps_or_is_stopped_is_caught_by_the_wall_clock_limit():
    """No CPU used, so only the wall-clock backstop can end these (here 1 s, not the default minutes)."""
    marker = f"rftc-test-{os.getpid()}-{time.monotonic_ns()}"

    def starts_and_sleeps() -> None:
        subprocess.Popen(["sh", "-c", f"sleep 300 # {marker}"])
        time.sleep(300)

    wall = r"the C did not finish within the wall-clock limit of 1 s and was stopped \(it used less than its CPU time limit of 60 s"
    with pytest.raises(CheckFailed, match=rf"^x: check 'replay' failed: {wall}"):
        run_in_child("x: check 'replay'", 60, starts_and_sleeps, wall=1)
    assert _gone(marker)
    with pytest.raises(CheckFailed, match=rf"^t failed: {wall}"):
        run_in_child("t", 60, lambda: os.kill(os.getpid(), signal.SIGSTOP), wall=1)


def test_the_wall_clock_backstop_is_generous_and_the_help_states_it(capsys):
    assert wall_backstop(16) == 20 * 16
    assert wall_backstop(1) == wall_backstop(0.5) == 300  # never less than five minutes
    with pytest.raises(SystemExit):
        main(["verify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "the CPU time one check's run of the C may use" in text
    assert f"after {WALL_FACTOR:g} times this in wall-clock time, never less than {WALL_MIN_SECONDS / 60:g} minutes" in text


def _cpu_burn(seconds: float) -> None:
    """Use ``seconds`` of this process's CPU time."""
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_a_child_starved_of_the_cpu_is_not_stopped_and_one_that_computes_past_the_limit_is():
    """Starved to the extreme: the child is stopped (SIGSTOP) for 3 s of wall-clock time, six
    times its CPU limit, by a helper that then continues it (SIGCONT). Counted in wall time,
    as before, the limit ran out while the child waited its turn; in CPU time it uses 0.1 s
    of its 0.5 s. The same child computing for 5 s is stopped at the CPU limit."""

    def starved(work: float) -> str:
        me = os.getpid()
        if os.fork() == 0:  # the helper: it holds no result; it only wakes the child
            try:
                time.sleep(3)
                os.kill(me, signal.SIGCONT)
            finally:
                os._exit(0)
        os.kill(me, signal.SIGSTOP)
        _cpu_burn(work)
        return "finished"

    start = time.monotonic()
    assert run_in_child("t", 0.5, lambda: starved(0.1), wall=HANG) == "finished"
    assert time.monotonic() - start > 0.5  # not a timing claim: the limit was passed in wall time
    with pytest.raises(CheckFailed, match="the C used more than its CPU time limit of 0.5 s"):
        run_in_child("t", 0.5, lambda: starved(5), wall=HANG)


def test_the_cpu_time_counts_what_the_child_started():
    """A process the child started and still runs burns CPU in its stead (a QEMU board, a
    compiler): the child only sleeps, yet the limit runs out. The child never reaps the
    spinner, so its CPU is not in the child's own count (cutime): only reading the running
    descendants finds it (else only the wall-clock limit would end this)."""

    def sleeps_beside_a_spinner() -> None:
        subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(HANG)

    with pytest.raises(CheckFailed, match="the C used more than its CPU time limit of 0.5 s"):
        run_in_child("t", 0.5, sleeps_beside_a_spinner, wall=HANG)


def test_cpu_seconds_reads_the_cpu_time_of_a_process():
    before = cpu_seconds(os.getpid())
    spent = time.process_time()
    _cpu_burn(0.3)
    spent = time.process_time() - spent
    # /proc's ticks (10 ms) against the interpreter's own clock, a second method
    assert abs((cpu_seconds(os.getpid()) - before) - spent) < 0.05


ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"


@pytest.mark.parametrize(
    ("statement", "reason"),
    [
        ("*(volatile int *)0 = 0;", "the C was killed by SIGSEGV"),
        pytest.param("for (;;) {}", "the C used more than its CPU time limit of 3 s", marks=pytest.mark.slow),  # spends its limit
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
    limit = ["--time-limit", "3"] if "for" in statement else []  # CPU s; every arm check needs < 0.25 s
    done = _verify([str(ARM), "--c-dir", str(c_dir), *limit])
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"rftc verify: arm: check 'closed loop' failed: {reason}"), done.stderr
    assert "Traceback" not in done.stderr + done.stdout


def test_the_kernel_stops_a_spinning_child_when_the_parent_cannot_look(monkeypatch):
    """RLIMIT_CPU, set in the child a little above the limit (here 2 s of CPU for 0.5 s):
    with the parent's reading of the CPU time blinded, SIGXCPU still ends the spin, and it is
    reported as the CPU limit, not as a signal."""
    import rftc.verification.harness.child as c_child

    monkeypatch.setattr(c_child, "cpu_seconds", lambda pid: 0.0)
    with pytest.raises(CheckFailed, match=r"^t failed: the C used more than its CPU time limit of 0.5 s and was stopped"):
        run_in_child("t", 0.5, _spin, wall=HANG)
