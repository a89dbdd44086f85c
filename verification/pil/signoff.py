"""The facts an embedded engineer signs off on, per Cortex-M target build (float and double).

For the design's generated C and, beside it, CasADi's generated C of the same law
(``casadi_step``: eq. 12 then one Euler step of eq. 11, as a CasADi user would write it)
behind the same ``NAME_init``/``NAME_step`` interface (:data:`CASADI_ADAPTER`):

- **Flash and RAM** from the linked ELF (``arm-none-eabi-size``): a minimal firmware
  whose main calls init once and step forever on volatile inputs, against the same
  firmware with the two calls taken out, both linked with ``--gc-sections`` (newlib-nano,
  no semihosting). The difference is what the controller costs: its code, the libm and
  soft-float routines it pulls in, its constants, and its state (a static here).
- **Worst-case stack** of step and of init: the call graph of the linked ELF
  (``objdump -d``: ``bl``/``b.w`` to a function symbol), each function's frame from
  ``-fstack-usage`` where the compiler saw it (the controller's own files) and from its
  prologue otherwise (newlib's prebuilt libm: ``push``, ``vpush``, ``sub sp``); the
  deepest path. An indirect call or a recursion makes it unbounded (None).
- **Instructions per step** on the board over the whole of experiment 1 (closed loop,
  ideal sensor; ``pil``): mean and max.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import casadi as ca

from rftc.designer.design import Design, derive
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.verification.experiments import experiment_signals, ideal_sensor, paper_experiment, rig_plant
from rftc.verification.pil.board import Firmware, build_firmware, compile_unit, run_tool, write_target_files
from rftc.verification.pil.casadi_step import FUNCTION, step_function
from rftc.verification.pil.casadi_step import generate as generate_casadi
from rftc.verification.pil.loop import board_closed_loop

#: the minimal firmware: ``@CALLS@`` is the init and step calls, or nothing
_SIZE_MAIN = r"""/* rftc sign-off: the smallest firmware that runs the controller (verification/pil/signoff.py). */
#include "@P@.h"
volatile @P@_real rftc_y, rftc_r[@U@_N + 1], rftc_u;
static @P@_state rftc_s;
int main(void)
{
    @P@_real r[@U@_N + 1];
    int i;
    @INIT@
    for (;;) {
        for (i = 0; i <= @U@_N; ++i) r[i] = rftc_r[i];
        rftc_u = @STEP@;
    }
}
"""

#: NAME.h/NAME.c around CasADi's cas_step: the state and calls the PIL and the sizes use
CASADI_ADAPTER_H = r"""/* CasADi's generated C of the law behind rftc's interface (verification/pil/signoff.py). */
#ifndef @U@_H
#define @U@_H
typedef @REAL@ @P@_real;
#define @U@_N @N@
#define @U@_NX @NX@
typedef struct { @P@_real xhat[@U@_NX]; @P@_real u; int fault; @P@_real xhat0_lo; } @P@_state;
void @P@_init(@P@_state *s, @P@_real y0);
@P@_real @P@_step(@P@_state *s, @P@_real y, const @P@_real *r);
#endif
"""
CASADI_ADAPTER_C = r"""#include "@P@.h"
#include "@F@.h"
void @P@_init(@P@_state *s, @P@_real y0)
{
    int j;
    s->xhat[0] = y0;
    for (j = 1; j < @U@_NX; ++j) s->xhat[j] = 0;
    s->u = 0;
    s->fault = 0;
    s->xhat0_lo = 0;
}
@P@_real @P@_step(@P@_state *s, @P@_real y, const @P@_real *r)
{
    const casadi_real *arg[@ARG@];
    casadi_real *res[@RES@], w[@W@], u, next[@U@_NX];
    casadi_int iw[@IW@];
    int j;
    arg[0] = s->xhat; arg[1] = &y; arg[2] = r; arg[3] = &s->u;
    res[0] = &u; res[1] = next;
    (void)@F@(arg, res, iw, w, 0);
    for (j = 0; j < @U@_NX; ++j) s->xhat[j] = next[j];
    s->u = u;
    return u;
}
"""


@dataclass(frozen=True)
class BuildFacts:
    """One row of the sign-off table."""

    label: str  # "rftc" or "CasADi"
    scalar: str
    flash: int  # bytes of flash the controller adds (code, libm, constants)
    ram: int  # bytes of static RAM it adds (its state, libm's data)
    stack_step: int | None  # worst-case bytes of stack of a step; None: unbounded
    stack_init: int | None
    instructions_mean: float
    instructions_max: float
    samples: int
    libm: tuple[str, ...]  # the library functions the step reaches

    def as_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


def casadi_files(design: Design, folder: Path) -> None:
    """CasADi's cas_step.c/.h and the adapter NAME.h/NAME.c in ``folder``."""
    scalar = design.spec.codegen.scalar
    generate_casadi(design, scalar, folder)
    fn: ca.Function = step_function(design)
    subs = {
        "@P@": design.name,
        "@U@": design.name.upper(),
        "@F@": FUNCTION,
        "@REAL@": scalar,
        "@N@": str(design.n),
        "@NX@": str(design.N),
        "@ARG@": str(max(fn.sz_arg(), 4)),
        "@RES@": str(max(fn.sz_res(), 2)),
        "@W@": str(max(fn.sz_w(), 1)),
        "@IW@": str(max(fn.sz_iw(), 1)),
    }
    for name, text in ((f"{design.name}.h", CASADI_ADAPTER_H), (f"{design.name}.c", CASADI_ADAPTER_C)):
        for key, value in subs.items():
            text = text.replace(key, value)
        (folder / name).write_text(text)


def _size(board: Board, elf: Path) -> tuple[int, int]:
    """(flash = text + data, RAM = data + bss) of a linked ELF."""
    text, data, bss = (int(v) for v in run_tool([board.size, str(elf)], elf.parent).splitlines()[1].split()[:3])
    return text + data, data + bss


def _link_sized(design: Design, board: Board, folder: Path, units: list[str], calls: bool) -> Path:
    name = design.name
    main = _SIZE_MAIN.replace("@P@", name).replace("@U@", name.upper())
    main = main.replace("@INIT@", f"{name}_init(&rftc_s, rftc_y);" if calls else "(void)rftc_s;")
    main = main.replace("@STEP@", f"{name}_step(&rftc_s, rftc_y, r)" if calls else "r[0]")
    stem = "size_main" if calls else "size_empty"
    (folder / f"{stem}.c").write_text(main)
    compile_unit(board, folder, f"{stem}.c", ("-fstack-usage",))
    objects = [f"{stem}.o", *(Path(u).stem + ".o" for u in units), "startup.o"] if calls else [f"{stem}.o", "startup.o"]
    elf = folder / f"{stem}.elf"
    script = board.ldflags[:2]
    run_tool([board.cc, *board.cpu_flags, *objects, *script, "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-lm", "-o", elf.name], folder)
    return elf


def stack_usage(folder: Path) -> dict[str, int]:
    """Frame bytes per function from the ``.su`` files of ``folder`` (-fstack-usage)."""
    out: dict[str, int] = {}
    for su in folder.glob("*.su"):
        for line in su.read_text().splitlines():
            where, size, _kind = line.split("\t")
            out[where.rsplit(":", 1)[-1]] = int(size)
    return out


_FUNCTION = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_CALL = re.compile(r"\t(?:bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>$")
_PUSH = re.compile(r"\t(?:push|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}")
_VPUSH = re.compile(r"\tvpush\s*\{([^}]*)\}")
_SUB_SP = re.compile(r"\tsub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _registers(text: str) -> list[str]:
    regs: list[str] = []
    for part in text.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = part.split("-")
            regs += [f"{lo[0]}{i}" for i in range(int(lo[1:]), int(hi[1:]) + 1)]
        elif part:
            regs.append(part)
    return regs


def call_graph(board: Board, elf: Path) -> tuple[dict[str, set[str]], dict[str, int], set[str]]:
    """(callees, prologue frame bytes, functions with an indirect call) of every function in ``elf``."""
    dump = run_tool([board.cc.replace("gcc", "objdump"), "-d", "--no-show-raw-insn", str(elf)], elf.parent)
    calls: dict[str, set[str]] = {}
    frame: dict[str, int] = {}
    indirect: set[str] = set()
    current = None
    for line in dump.splitlines():
        m = _FUNCTION.match(line)
        if m:
            current = m.group(1)
            calls[current], frame[current] = set(), 0
            continue
        if current is None:
            continue
        if (m := _CALL.search(line)) and m.group(1) != current:
            calls[current].add(m.group(1))
        elif m := _PUSH.search(line):
            frame[current] += 4 * len(_registers(m.group(1)))
        elif m := _VPUSH.search(line):
            frame[current] += sum(8 if r.startswith("d") else 4 for r in _registers(m.group(1)))
        elif m := _SUB_SP.search(line):
            frame[current] += int(m.group(1))
        elif re.search(r"\tblx\s+r\d+", line):
            indirect.add(current)
    return calls, frame, indirect


def worst_stack(root: str, calls: dict[str, set[str]], frame: dict[str, int], indirect: set[str]) -> int | None:
    """The deepest stack from ``root`` over the call graph; None for recursion or an indirect call."""
    known: dict[str, int | None] = {}

    def depth(fn: str, path: frozenset[str]) -> int | None:
        if fn in path or fn in indirect:
            return None
        if fn not in known:
            below = [depth(c, path | {fn}) for c in calls.get(fn, ())]
            known[fn] = None if any(b is None for b in below) else frame.get(fn, 0) + max([b for b in below if b is not None], default=0)
        return known[fn]

    return depth(root, frozenset())


def reachable(root: str, calls: dict[str, set[str]]) -> set[str]:
    seen, todo = set(), [root]
    while todo:
        fn = todo.pop()
        if fn not in seen:
            seen.add(fn)
            todo += calls.get(fn, ())
    return seen


def build_facts(design: Design, board: Board, folder: Path, casadi: bool, duration: Fraction | None = None) -> BuildFacts:
    """The sign-off row of ``design``'s C (or CasADi's, ``casadi``) on ``board``; the
    instructions over experiment 1, or its first ``duration`` seconds."""
    folder.mkdir(parents=True)
    write_target_files(design, board, folder, None)
    units = [f"{design.name}.c"]
    if casadi:
        casadi_files(design, folder)
        units.append(f"{FUNCTION}.c")
    for unit in (*units, "startup.c"):
        compile_unit(board, folder, unit, ("-fstack-usage",))
    with_calls, without = _link_sized(design, board, folder, units, True), _link_sized(design, board, folder, units, False)
    (flash, ram), (flash0, ram0) = _size(board, with_calls), _size(board, without)
    calls, prologue, indirect = call_graph(board, with_calls)
    frames = {**prologue, **stack_usage(folder)}
    own = {fn for fn in calls if fn.startswith(f"{design.name}_") or fn == FUNCTION or fn.startswith(f"{FUNCTION}_") or fn.startswith("casadi_")}
    step = f"{design.name}_step"
    libm = tuple(sorted(reachable(step, calls) - own - {step}))
    firmware = _pil_firmware(design, board, folder / "pil", casadi)
    exp = paper_experiment(design.spec, 1)
    exp = exp if duration is None else dataclasses.replace(exp, duration=duration)
    _, run = board_closed_loop(firmware, rig_plant(design.spec), experiment_signals(design.spec, exp))
    return BuildFacts(
        label="CasADi" if casadi else "rftc",
        scalar=design.spec.codegen.scalar,
        flash=flash - flash0,
        ram=ram - ram0,
        stack_step=worst_stack(step, calls, frames, indirect),
        stack_init=worst_stack(f"{design.name}_init", calls, frames, indirect),
        instructions_mean=float(run.instructions.mean()),
        instructions_max=float(run.instructions.max()),
        samples=int(run.instructions.size),
        libm=libm,
    )


def _pil_firmware(design: Design, board: Board, folder: Path, casadi: bool) -> Firmware:
    if not casadi:
        return build_firmware(design, board, folder)
    source = folder.parent / "casadi-source"
    source.mkdir()
    casadi_files(design, source)
    return build_firmware(design, board, folder, source, (f"{FUNCTION}.c", f"{FUNCTION}.h"))


def signoff(design: Design, board: Board, folder: Path, duration: Fraction | None = None) -> list[BuildFacts]:
    """The sign-off rows of ``design`` on ``board``: rftc and CasADi, float and double (ideal sensor)."""
    rows = []
    for scalar in ("float", "double"):
        spec = ideal_sensor(dataclasses.replace(design.spec, codegen=dataclasses.replace(design.spec.codegen, scalar=scalar)))
        d = derive(spec)
        for casadi in (False, True):
            rows.append(build_facts(d, board, folder / f"{scalar}-{'casadi' if casadi else 'rftc'}", casadi, duration))
    return rows
