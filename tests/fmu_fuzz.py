"""Build and run the fuzz of an FMU's fmi2 functions (``fmu_fuzz_driver.c``) under
AddressSanitizer and UBSan: ``tests/test_fmu_bounds.py`` runs it with a fixed seed,
``bench/fmu_fuzz.py`` for longer and over many seeds."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import fmpy

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design

DRIVER = Path(__file__).with_name("fmu_fuzz_driver.c")
FMPY_HEADERS = Path(fmpy.__file__).parent / "c-code"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]


def build(design: Design, folder: Path) -> Path:
    """The fuzz executable for ``design``'s FMU sources, built into ``folder``."""
    files = generate_files(design, "fmu")
    for name, text in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)
    exe = folder / "fmu_fuzz"
    name = design.name
    cmd = ["gcc", "-std=c99", *SANITIZE, "-DRFTC_FMI2_OFFICIAL_HEADERS", f"-I{FMPY_HEADERS}", "-Isources"]
    cmd += [f"sources/{name}.c", f"sources/{name}_fmi2.c", str(DRIVER), "-o", str(exe), "-lm"]
    done = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    if done.returncode != 0:
        raise AssertionError(done.stderr)
    return exe


def guid(folder: Path) -> str:
    text = (folder / "modelDescription.xml").read_text()
    match = re.search(r'guid="(\{[^"]+\})"', text)
    assert match, "no guid in modelDescription.xml"
    return match["guid"] if "guid" in match.groupdict() else match[1]


def run(exe: Path, design: Design, calls: int, seed: int, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """One fuzz run: ``calls`` random calls from ``seed``; the process's result."""
    folder = exe.parent
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1", "PATH": "/usr/bin:/bin", "RFTC_FUZZ_ALARM": "30"}
    return subprocess.run(
        [str(exe), guid(folder), str(calls), str(seed), "8", repr(float(design.spec.ts))], capture_output=True, text=True, timeout=timeout, env=env
    )
