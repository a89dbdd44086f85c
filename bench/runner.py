"""Build the step driver of one design and measure it: callgrind instructions and ns.

Instructions: ``valgrind --tool=callgrind --toggle-collect=FUNC`` collects only while
FUNC (the step function of one implementation) is on the stack, so the total is the
step's inclusive cost, libm calls included. Two runs with K1 < K2 steps are subtracted
and divided by K2 − K1: one-time costs inside the first calls (lazy PLT binding of
``pow``, cold paths) cancel, and what remains is the mean over steps K1+1..K2, which
are identical in both runs because the inputs are deterministic. The same difference
of callgrind's call counts gives the libm calls per step (pow, log, exp).

Time: the driver's ``time`` mode runs every implementation in turn, REPS rounds of K
steps each timed with clock_gettime(CLOCK_MONOTONIC); the median over rounds is kept.
Rounds interleave the implementations so that a slow spell of a shared machine hits
all of them alike.
"""

from __future__ import annotations

import re
import statistics
import subprocess
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import casadi_step
import sources

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design
from rftc.verification.harness.files import write_tree

CC = "gcc"
#: the same flags for all three implementations (CasADi's C needs nothing more)
CFLAGS = ["-O2", "-std=c99"]
VARIANTS = ("rftc", "casadi", "naive")
#: the libm functions whose calls are counted, by callee name (any variant: pow, powf, __pow_fma)
LIBM = {name: re.compile(rf"^(__)?{name}(f)?([@_]|$)") for name in ("pow", "log", "exp")}


@dataclass(frozen=True)
class Count:
    """Callgrind totals of one run: instructions collected and libm calls from our code."""

    instructions: int
    calls: dict[str, int]

    @property
    def pow_calls(self) -> int:
        return self.calls["pow"]


def _run(cmd: list[str], cwd: Path | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")
    return proc.stdout


def _units(design: Design) -> list[str]:
    # separate translation units: no step function can be inlined into the driver,
    # so callgrind's toggle sees each of them as one function
    return [f"{design.name}.c", f"{casadi_step.FUNCTION}.c", "naive.c", "driver.c"]


def write_sources(design: Design, folder: Path) -> None:
    """Write the three implementations and the driver into ``folder`` (Python only).

    Kept apart from ``compile_driver`` so that CasADi, which is not known to be
    thread-safe, runs in one thread while the compilers run in parallel.
    """
    rendered = generate_files(design)
    files = {name: rendered[name] for name in (f"{design.name}.c", f"{design.name}.h")}
    write_tree(folder, {**files, "naive.c": sources.naive_source(design), "driver.c": sources.driver_source(design)})
    casadi_step.generate(design, design.spec.codegen.scalar, folder)


def compile_driver(design: Design, folder: Path) -> Path:
    """Compile every unit with CFLAGS and link the driver; returns the executable."""
    units = _units(design)
    for unit in units:
        _run([CC, *CFLAGS, "-c", unit, "-o", unit[:-2] + ".o"], cwd=folder)
    exe = folder / "driver"
    _run([CC, *(u[:-2] + ".o" for u in units), "-o", str(exe), "-lm"], cwd=folder)
    return exe


def step_symbol(design: Design, variant: str) -> str:
    """The C function whose inclusive cost is one step of ``variant``."""
    return {"rftc": f"{design.name}_step", "casadi": casadi_step.FUNCTION, "naive": sources.NAIVE_FUNCTION}[variant]


def callgrind(exe: Path, symbol: str, variant: str, steps: int) -> Count:
    """One callgrind run of ``steps`` steps of ``variant``, collecting inside ``symbol``."""
    out = exe.parent / f"callgrind.{variant}.{steps}.out"
    _run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--toggle-collect={symbol}",
            "--compress-strings=no",
            "--compress-pos=no",
            f"--callgrind-out-file={out}",
            str(exe),
            "count",
            variant,
            str(steps),
        ]
    )
    return _parse(out.read_text(), str(exe))


def _parse(text: str, exe: str) -> Count:
    """Total Ir, and calls to pow, log, exp (any libm variant) made from the driver's object."""
    total = None
    calls = dict.fromkeys(LIBM, 0)
    ob = callee = None
    for line in text.splitlines():
        if line.startswith("ob="):
            ob = line[3:]
        elif line.startswith("cfn="):
            callee = line[4:]
        elif line.startswith("calls=") and ob == exe and callee:
            for name, pattern in LIBM.items():
                if pattern.match(callee):
                    calls[name] += int(line[6:].split()[0])
        elif line.startswith("totals:") or (line.startswith("summary:") and total is None):
            total = int(line.split()[1])
    if total is None:
        raise RuntimeError("callgrind output without totals")
    return Count(total, calls)


def per_step(low: Count, high: Count, k_low: int, k_high: int) -> tuple[float, dict[str, float]]:
    """(instructions, libm calls by name) per step from two runs: the difference over k_high − k_low."""
    span = k_high - k_low
    return (high.instructions - low.instructions) / span, {k: (high.calls[k] - low.calls[k]) / span for k in LIBM}


@dataclass(frozen=True)
class Timing:
    """Median ns per step of each variant, and each variant's checksum."""

    ns: dict[str, float]
    checksum: dict[str, float]


def timing(exe: Path, steps: int, reps: int) -> Timing:
    """The driver's ``time`` mode: the median over ``reps`` interleaved rounds."""
    samples: dict[str, list[float]] = defaultdict(list)
    checksum: dict[str, float] = {}
    for line in _run([str(exe), "time", str(steps), str(reps)]).splitlines():
        kind, variant, value, *_ = line.split()
        if kind == "ns":
            samples[variant].append(float(value))
        else:
            checksum[variant] = float(value)
    return Timing({v: statistics.median(samples[v]) for v in VARIANTS}, checksum)
