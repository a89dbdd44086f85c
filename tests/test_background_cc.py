"""Background compiles: the starter and the workers it forks meanwhile get the whole file, or the error."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rftc.designer.errors import CheckFailed
from rftc.verification.background_cc import BackgroundCompile
from rftc.verification.pool import Pool

CC = shutil.which("cc") or shutil.which("gcc")
# Big enough that the compile is still running when the workers fork and look for it.
SOURCE = "double f(double x) {\n" + "".join(f"  x = x * 1.0000001 + {i}.5;\n" for i in range(3000)) + "  return x;\n}\n"


def _start(tmp_path: Path, text: str) -> BackgroundCompile:
    src = tmp_path / "f.c"
    src.write_text(text)
    return BackgroundCompile([str(CC), "-O2", "-c", str(src)], tmp_path / "f.o", "the test's C")


_JOBS: list[BackgroundCompile] = []  # reaches the workers by fork, as the build's compiles do


def _wait_size(_: int) -> int:
    return _JOBS[-1].wait().stat().st_size


def _object_size(tmp_path: Path) -> int:
    job = _start(tmp_path, SOURCE)
    return job.wait().stat().st_size


def test_workers_forked_during_the_compile_wait_for_the_whole_file(tmp_path):
    job = _start(tmp_path, SOURCE)
    _JOBS.append(job)
    assert not job.out.exists()  # still compiling when the workers fork
    with Pool(2) as pool:
        sizes = pool.map(_wait_size, [0, 1])
    whole = job.wait().stat().st_size
    assert sizes == [whole, whole] and whole > 1000
    assert not Path(f"{job.out}.part").exists() and not Path(f"{job.out}.failed").exists()
    again = tmp_path / "again"
    again.mkdir()
    assert _object_size(again) == whole  # the same object as a compile nobody raced


def test_a_failed_compile_is_one_line_naming_the_error_in_starter_and_workers(tmp_path):
    job = _start(tmp_path, "int f(void) { return undeclared_name; }\n")
    _JOBS.append(job)
    with Pool(2) as pool:
        futures = [pool.submit(_wait_size, i) for i in range(2)]
        for future in futures:
            with pytest.raises(CheckFailed, match="the test's C does not compile: .*undeclared_name"):
                future.result()
    with pytest.raises(CheckFailed, match="undeclared_name"):
        job.wait()
    assert not job.out.exists()
