"""Cortex-M4F benchmark: flash size and instructions per step on QEMU's mps2-an386 board.

Run: python bench/cortex_m4f.py [--smoke]      (needs gcc-arm-none-eabi, libnewlib-arm-none-eabi,
                                               qemu-system-arm; CasADi from the venv)

For the paper's design and its GPI baseline, float and double, three implementations of
the same step (bench/step_cost.py's: (a) rftc's ``NAME_step``, (b) CasADi's
``CodeGenerator`` C of eqs. (11)-(12), (c) a naive C with one pow per power term) are
compiled with the cortex-m4f target's flags (``rftc.designer.targets.cortex_m4f.target``:
-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 -std=c99).

1. Size: ``arm-none-eabi-size`` of each object (text = flash; data and bss must be 0),
   and of the functions a firmware calling only ``NAME_init`` and ``NAME_step`` keeps
   when it links with -ffunction-sections -Wl,--gc-sections (``nm -S``). CasADi's C in
   float still calls the double ``pow`` (bench/casadi_step.py), i.e. software double on
   this FPU.
2. Instructions per step: the driver of bench/sources.py (the same inputs and runners
   as the host benchmark) runs on ``qemu-system-arm -M mps2-an386 -icount shift=0``:
   each guest instruction advances virtual time by 1 ns and SysTick counts the 25 MHz
   processor clock, so one tick is 40 instructions. A loop of 12 001 instructions
   calibrates that factor on every run. Each variant runs K1 and K2 steps between two
   SysTick reads; (T(K2) − T(K1))·factor/(K2 − K1) cancels everything outside the
   loop; what remains includes the runner's few instructions per step (load the
   inputs, accumulate |u|), the same for all three. QEMU counts instructions, not
   cycles: a real M4F takes 1 cycle for most, more for loads, branches, divides and
   the FPU's VDIV/VSQRT.

Everything compiled goes to a temporary folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi_step
import report
import sources

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.spec.model import load_spec
from rftc.designer.targets.cortex_m4f import target as m4f

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"
VARIANTS = ("rftc", "casadi", "naive")
GOAL_FLASH = 1024  # bytes of flash for the float controller
GOAL_RATIO = 0.5  # rftc's instructions per step vs CasADi's
CALIBRATION_INSTRUCTIONS = 12001  # the asm loop below: 1 + 1000 * (10 nop + subs + bne)

_MAIN = r"""
#include <stdint.h>
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static unsigned long elapsed(uint32_t before, uint32_t after) { return (unsigned long)((before - after) & 0xFFFFFFu); }

static void calibration_loop(void)
{
    __asm__ volatile("mov r0, #1000\n1:\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tsubs r0, r0, #1\n\tbne 1b"
                     ::: "r0", "cc");
}

int main(void)
{
    const long K[2] = {@K1@, @K2@};
    uint32_t a, b;
    double sum;
    int v, j;
    make_inputs();
    SYST_RVR = 0xFFFFFFu; /* a 24-bit down counter on the processor clock, no interrupt */
    SYST_CVR = 0;
    SYST_CSR = 5;
    a = SYST_CVR;
    calibration_loop();
    b = SYST_CVR;
    printf("calibrate %lu\n", elapsed(a, b));
    for (v = 0; v < 3; ++v)
        for (j = 0; j < 2; ++j) {
            a = SYST_CVR;
            sum = RUNNERS[v](K[j]);
            b = SYST_CVR;
            printf("ticks %s %ld %lu %.9g\n", NAMES[v], K[j], elapsed(a, b), sum);
        }
    return 0;
}
"""


@dataclass(frozen=True)
class Sizes:
    k_low: int
    k_high: int


FULL, SMOKE = Sizes(1024, 3072), Sizes(16, 48)


def _run(cmd: list[str], cwd: Path | None = None, timeout: float = 600) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")
    return proc.stdout


def _compile(unit: str, folder: Path, extra: tuple[str, ...] = ()) -> Path:
    """Compile ``unit`` (in the case folder, the parent of ``folder`` when that is a subfolder)."""
    source = next(p for p in (folder / unit, folder.parent / unit) if p.is_file())
    obj = folder / (unit[:-2] + ".o")
    _run([m4f.CC, *m4f.CPU_FLAGS, *m4f.CFLAGS, *extra, "-I", str(source.parent), "-c", str(source), "-o", str(obj)], cwd=folder)
    return obj


def object_size(obj: Path) -> tuple[int, int, int]:
    """(text, data, bss) bytes of an object, from arm-none-eabi-size."""
    line = _run([m4f.SIZE, str(obj)]).splitlines()[1].split()
    return int(line[0]), int(line[1]), int(line[2])


def symbol_sizes(obj: Path) -> dict[str, int]:
    """Bytes of each function in an object (nm -S)."""
    out = {}
    for line in _run(["arm-none-eabi-nm", "-S", str(obj)]).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "Tt":
            out[parts[3]] = int(parts[1], 16)
    return out


@dataclass
class Case:
    label: str
    design: Design
    sizes: dict[str, tuple[int, int, int]] = dataclasses.field(default_factory=dict)
    functions: dict[str, int] = dataclasses.field(default_factory=dict)
    instructions: dict[str, float] = dataclasses.field(default_factory=dict)
    checksums: dict[str, str] = dataclasses.field(default_factory=dict)
    factor: float = 0.0
    small: int = 0  # text of NAME.o at -Os


def measure(case: Case, folder: Path, sizes: Sizes) -> None:
    design = case.design
    folder.mkdir(parents=True)
    files = generate_files(design, "cortex-m4f")
    for name, text in files.items():
        (folder / name).write_text(text)
    casadi_step.generate(design, design.spec.codegen.scalar, folder)
    (folder / "naive.c").write_text(sources.naive_source(design))
    main = _MAIN.replace("@K1@", str(sizes.k_low)).replace("@K2@", str(sizes.k_high))
    (folder / "driver.c").write_text(sources.driver_body(design) + main)
    units = {"rftc": f"{design.name}.c", "casadi": f"{casadi_step.FUNCTION}.c", "naive": "naive.c"}
    objects = {v: _compile(u, folder) for v, u in units.items()}
    case.sizes = {v: object_size(o) for v, o in objects.items()}
    (folder / "Os").mkdir()
    case.small = object_size(_compile(units["rftc"], folder / "Os", ("-Os",)))[0]
    case.functions = symbol_sizes(objects["rftc"])
    startup = _compile("startup.c", folder)
    driver = _compile("driver.c", folder)
    elf = folder / "driver.elf"
    _run([m4f.CC, *m4f.CPU_FLAGS, str(driver), *(str(o) for o in objects.values()), str(startup), *m4f.LDFLAGS, "-lm", "-o", str(elf)], cwd=folder)
    qemu = [*m4f.QEMU[:-1], "-icount", "shift=0", m4f.QEMU[-1], str(elf)]
    text = _run(qemu, timeout=1200)
    calibration = int(re.search(r"^calibrate (\d+)$", text, re.M).group(1))
    case.factor = CALIBRATION_INSTRUCTIONS / calibration
    ticks = {(m.group(1), int(m.group(2))): (int(m.group(3)), m.group(4)) for m in re.finditer(r"^ticks (\w+) (\d+) (\d+) (\S+)$", text, re.M)}
    for v in VARIANTS:
        low, high = ticks[v, sizes.k_low], ticks[v, sizes.k_high]
        case.instructions[v] = (high[0] - low[0]) * case.factor / (sizes.k_high - sizes.k_low)
        case.checksums[v] = high[1]


def cases() -> list[Case]:
    paper = load_spec(EXAMPLE)
    out = []
    for label, spec in (("paper FT (2,3)", paper), ("paper GPI (2,3)", paper.linear_baseline())):
        for scalar in ("float", "double"):
            out.append(Case(label, derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))))
    return out


def firmware_bytes(case: Case) -> int:
    """Flash of what a firmware calling NAME_init and NAME_step keeps with --gc-sections."""
    return sum(case.functions[f"{case.design.name}_{f}"] for f in ("init", "step"))


def print_tables(all_cases: list[Case], sizes: Sizes) -> None:
    rows = []
    for c in all_cases:
        n = c.design.name
        rows.append(
            [
                c.label,
                c.design.spec.codegen.scalar,
                *(str(c.sizes[v][0]) for v in VARIANTS),
                str(c.small),
                str(firmware_bytes(c)),
                " ".join(f"{k.removeprefix(n + '_')} {s}" for k, s in sorted(c.functions.items())),
                str(max(c.sizes[v][1] + c.sizes[v][2] for v in VARIANTS)),
            ]
        )
    report.table(
        "1. flash (text bytes of each object; a = rftc NAME.o, b = CasADi cas_step.o, c = naive.o); init+step = what a firmware "
        "calling only those keeps with -ffunction-sections -Wl,--gc-sections",
        ["design (n,m)", "scalar", "text a", "text b", "text c", "a at -Os", "init+step a", "functions of a (bytes)", "data+bss"],
        rows,
    )
    rows = []
    for c in all_cases:
        ir = c.instructions
        rows.append(
            [
                c.label,
                c.design.spec.codegen.scalar,
                *(report.fmt(ir[v]) for v in VARIANTS),
                report.fmt(ir["rftc"] / ir["casadi"], 3),
                report.fmt(ir["rftc"] / ir["naive"], 3),
                report.fmt(c.factor, 3),
                " / ".join(c.checksums[v] for v in VARIANTS),
            ]
        )
    report.table(
        f"2. instructions per step on QEMU mps2-an386 (-icount shift=0, SysTick, (T(K2) - T(K1))/(K2 - K1), K1 = {sizes.k_low}, K2 = {sizes.k_high})",
        ["design (n,m)", "scalar", "instr a", "instr b", "instr c", "a/b", "a/c", "instr/tick", "checksums a / b / c"],
        rows,
    )


def print_goals(all_cases: list[Case]) -> None:
    print("\n## goals")
    paper_float = next(c for c in all_cases if not c.design.is_linear and c.design.spec.codegen.scalar == "float")
    whole, linked = paper_float.sizes["rftc"][0], firmware_bytes(paper_float)
    print(
        report.goal(
            f"paper's float controller <= {GOAL_FLASH} B of flash (what a firmware calling init and step links)",
            linked <= GOAL_FLASH,
            f"init+step {linked} B; the whole NAME.o {whole} B at -O2 ({paper_float.small} B at -Os)",
        )
    )
    print(
        report.goal(
            f"the whole float NAME.o at -O2 <= {GOAL_FLASH} B",
            whole <= GOAL_FLASH,
            f"{whole} B: -O2 copies step into run and law_/observe_ into their wrappers",
        )
    )
    for c in all_cases:
        if c.design.is_linear:
            continue
        ratio = c.instructions["rftc"] / c.instructions["casadi"]
        scalar = c.design.spec.codegen.scalar
        print(report.goal(f"{c.label} {scalar}: <= {GOAL_RATIO}x CasADi's instructions per step on the M4F", ratio <= GOAL_RATIO, f"{ratio:.3f}"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny step counts: the tables' shape only")
    args = parser.parse_args()
    missing = [t for t in (m4f.CC, m4f.SIZE, m4f.QEMU[0]) if shutil.which(t) is None]
    if missing:
        sys.exit(f"cortex_m4f: needs {', '.join(missing)} (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")
    sizes = SMOKE if args.smoke else FULL
    print("# rftc on a Cortex-M4F (QEMU)" + (" (smoke sizes: numbers are not meaningful)" if args.smoke else ""))
    print(f"# compiler: {_run([m4f.CC, '--version']).splitlines()[0]}; flags {' '.join((*m4f.CPU_FLAGS, *m4f.CFLAGS))}")
    print(f"# board   : {_run([m4f.QEMU[0], '--version']).splitlines()[0]}; {' '.join(m4f.QEMU[1:-1])} -icount shift=0")
    all_cases = cases()
    with tempfile.TemporaryDirectory(prefix="rftc-m4f-") as tmp:
        for i, case in enumerate(all_cases):
            measure(case, Path(tmp) / f"case{i}", sizes)
    print_tables(all_cases, sizes)
    print_goals(all_cases)


if __name__ == "__main__":
    main()
