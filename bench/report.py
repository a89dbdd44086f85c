"""Printing for the benchmarks: the machine and tools, fixed-width tables, the goals."""

from __future__ import annotations

import math
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path


def _first_line(cmd: list[str]) -> str:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unavailable"
    return (proc.stdout or proc.stderr).splitlines()[0].strip()


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_lines(cc: str, cflags: list[str]) -> list[str]:
    """What the numbers were measured on: CPU, cores, compiler, flags, tool versions."""
    import casadi  # the version is part of what is measured

    return [
        f"# machine : {cpu_model()}, {os.cpu_count()} cores ({platform.machine()}, {platform.system()})",
        f"# compiler: {_first_line([cc, '--version'])}; flags {' '.join(cflags)} -lm, the same for all three",
        f"# tools   : {_first_line(['valgrind', '--version'])}, CasADi {casadi.__version__}, Python {platform.python_version()}",
    ]


def ensure_valgrind() -> None:
    """Install valgrind with apt-get when it is missing and we are root; say so."""
    if shutil.which("valgrind"):
        return
    if os.geteuid() == 0 and shutil.which("apt-get"):
        print("# valgrind is missing: installing it with apt-get (root)", flush=True)
        subprocess.run(["apt-get", "update", "-qq"], check=True)
        subprocess.run(["apt-get", "install", "-y", "-qq", "valgrind"], check=True, stdout=subprocess.DEVNULL)
        if shutil.which("valgrind"):
            return
    sys.exit("step_cost: valgrind is required for instruction counts (apt-get install valgrind)")


def fmt(value: float, digits: int = 1) -> str:
    """A number for a table cell; non-finite values print as they are, never hidden."""
    return f"{value:.{digits}f}" if math.isfinite(value) else str(value)


def table(title: str, header: list[str], rows: list[list[str]]) -> None:
    """Print a titled table: the first column left-aligned, the rest right-aligned."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]

    def line(cells: list[str]) -> str:
        first = f"{cells[0]:<{widths[0]}}"
        return "  ".join([first, *(f"{c:>{w}}" for c, w in zip(cells[1:], widths[1:]))])

    print(f"\n## {title}")
    print(line(header))
    print("  ".join("-" * w for w in widths))
    for row in rows:
        print(line(row))


def goal(text: str, met: bool, detail: str) -> str:
    return f"[{'met' if met else 'NOT met'}] {text}: {detail}"
