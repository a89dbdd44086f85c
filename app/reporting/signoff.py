"""The report's sign-off section and its results.json entry (``rftc build --target cortex-m4f``).

The facts are ``rftc.verification.pil.signoff``'s: per target build (float, double), rftc's C
and CasADi's C of the same law, flash and RAM from the linked ELF, worst-case stack of step
and init, instructions per step over experiment 1 on the emulated board.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rftc.designer.design import Design
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.reporting.document import Section

if TYPE_CHECKING:
    from rftc.verification.pil.signoff import BuildFacts


def _bytes(value: int | None) -> str:
    return "unbounded" if value is None else str(value)


def signoff_section(design: Design, board: Board, rows: list[BuildFacts]) -> Section:
    sec = Section(f"Sign-off on the {board.core.split(',')[0]} ({board.target})", "signoff")
    table = [
        [
            r.scalar,
            r.label,
            r.flash,
            r.ram,
            _bytes(r.stack_step),
            _bytes(r.stack_init),
            f"{r.instructions_mean:.0f}",
            f"{r.instructions_max:.0f}",
            ", ".join(f for f in r.libm if not f.startswith("__aeabi_")) or "-",
        ]
        for r in rows
    ]
    sec.table(
        ["scalar", "C", "flash B", "RAM B", "stack step B", "stack init B", "instr/step mean", "instr/step max", "library functions of the step"],
        table,
        f"{design.name} on QEMU {board.machine} ({board.core}); experiment 1, closed loop with the plant on the host",
    )
    sec.para(
        "Flash and RAM: what the controller adds to a minimal firmware (main calling init once and step forever) linked with "
        "--gc-sections and newlib-nano, from arm-none-eabi-size of the two ELFs; RAM includes the state (a static there) and "
        "libm's data. Stack: the deepest path of the linked ELF's call graph, frames from -fstack-usage for the controller's "
        "files and from the prologues of newlib's prebuilt functions. Instructions: QEMU -icount shift=0 and SysTick "
        f"around every step of the {rows[0].samples}-sample closed loop (one tick = 40 instructions: each step is resolved "
        "to +-40, the mean is not); QEMU models neither caches nor pipeline timing, so these are instructions, not cycles. "
        "CasADi: its CodeGenerator's C of eq. 12 and one Euler step of eq. 11 (a float build still calls the double pow, "
        "in software on a single-precision FPU). rftc verify --target checks the C on the same board; docs/targets-cortex-m.md."
    )
    return sec


def signoff_results(board: Board, rows: list[BuildFacts]) -> dict[str, object]:
    return {"target": board.target, "board": board.machine, "core": board.core, "builds": [r.as_dict() for r in rows]}
