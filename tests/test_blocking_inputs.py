"""Inputs that hung or were exit 3 (issue 27): a FIFO as the spec, a FIFO named like a file
rftc writes in -o, C that includes a FIFO given to ``verify --c-dir`` (the compiler had no
time limit), a --c-dir the user may not read, ``rftc new`` with a file name too long for
the file system, a closed stdout, and names and numbers that only look right. Each is
now one line and exit 2 (exit 1 for C that does not compile), within a bounded time."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import EXAMPLE

from rftc.cli import main

RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]


def test_a_fifo_as_the_spec_is_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    assert main(["design", str(fifo)]) == 2
    assert "SPEC: must be a file, not a FIFO" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["Makefile", "paper.c", "paper.h"])
def test_a_fifo_named_like_a_generated_file_is_never_read(tmp_path, capsys, name):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / name)
    assert main(["generate", str(EXAMPLE), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a file rftc did not generate" in err, err
    assert sorted(p.name for p in out.iterdir()) == [name]  # nothing written
    assert main(["generate", str(EXAMPLE), "-o", str(out), "--force"]) == 0  # --force replaces it


def test_c_that_includes_a_fifo_fails_its_compile_within_the_limit(tmp_path, monkeypatch, capsys):
    import rftc.verification.harness.build as cbuild

    c_dir = tmp_path / "c"
    assert main(["generate", str(EXAMPLE), "-o", str(c_dir)]) == 0
    os.mkfifo(c_dir / "fifo.h")
    source = c_dir / "paper.c"
    source.write_text('#include "fifo.h"\n' + source.read_text())
    monkeypatch.setattr(cbuild, "COMPILE_SECONDS", 3.0)
    monkeypatch.setenv("RFTC_WORKERS", "1")  # the compiles run in this process, with the limit set above
    capsys.readouterr()
    assert main(["verify", str(EXAMPLE), "--c-dir", str(c_dir)]) == 1
    assert "C does not compile within 3 s" in capsys.readouterr().err


@pytest.mark.parametrize("spec", [EXAMPLE, EXAMPLE.parent / "two-link-arm.toml"], ids=["one joint", "two joints"])
def test_a_c_dir_the_user_may_not_read_is_exit_2(tmp_path, monkeypatch, capsys, spec):
    c_dir = tmp_path / "c"
    assert main(["generate", str(spec), "-o", str(c_dir)]) == 0
    c_dir.chmod(0)
    try:
        if os.geteuid() == 0:  # root reads it anyway: take root's view of the permission away
            real = os.access
            monkeypatch.setattr(os, "access", lambda p, mode, *a, **k: False if os.fspath(p) == str(c_dir) else real(p, mode, *a, **k))
        capsys.readouterr()
        assert main(["verify", str(spec), "--c-dir", str(c_dir)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--c-dir: cannot be read" in err, err
    finally:
        c_dir.chmod(0o755)


def test_rftc_new_with_a_name_too_long_for_the_file_system_is_exit_2(tmp_path, capsys):
    path = tmp_path / ("a" * 300 + ".toml")
    assert main(["new", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "PATH: cannot be written (File name too long)" in err, err


def test_a_closed_stdout_is_exit_2_without_a_traceback():
    done = subprocess.run([*RFTC, "design", str(EXAMPLE)], stdout=None, stderr=subprocess.PIPE, text=True, close_fds=True, preexec_fn=lambda: os.close(1))
    assert done.returncode == 2, done.stderr
    assert done.stderr == "rftc design: stdout: cannot be written (it is closed)\n"


def test_a_closed_stdout_is_not_handed_to_a_file_rftc_opens(tmp_path):
    # with descriptor 1 closed, the first file rftc opened would get it
    out = tmp_path / "out"
    done = subprocess.run([*RFTC, "generate", str(EXAMPLE), "-o", str(out)], stderr=subprocess.PIPE, text=True, preexec_fn=lambda: os.close(1))
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    generated = sorted(p.name for p in out.iterdir())
    for name in generated:
        assert "wrote" not in (out / name).read_text(errors="replace")[:200]


def test_the_fifo_checks_leave_an_ordinary_run_alone(tmp_path):
    out = tmp_path / "out"
    assert main(["generate", str(EXAMPLE), "-o", str(out)]) == 0
    assert main(["generate", str(EXAMPLE), "-o", str(out)]) == 0  # its own files are rftc's: rewritten
