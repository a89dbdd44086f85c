"""The Cortex-M4F target: the C99 controller plus a cross build and a QEMU board to run it on.

``NAME.h``/``NAME.c`` are the C99 target's, unchanged; the Makefile compiles them with
``arm-none-eabi-gcc`` for a Cortex-M4 with its single-precision FPU (hard float ABI)
into ``NAME.o``, the object to link into firmware, and prints its size. For running
without hardware it adds a minimal startup (vector table at 0 whose reset handler turns
the FPU on), a linker script for QEMU's ``mps2-an386`` board (a Cortex-M4F) and the
C99 example, linked with newlib's semihosting (``rdimon``) so that printf reaches the
host. ``-std=c99`` matters: it turns off floating-point contraction, so the FPU's
fused multiply-add is never used where the host build rounds twice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass

from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign
from rftc.designer.targets import JointTarget, Target
from rftc.designer.targets.c99 import joints as c99_joints
from rftc.designer.targets.c99.printer import C99Printer
from rftc.designer.targets.c99.target import EXTRA_WARNINGS, STATE_LAYOUT, render_context

#: The cross compiler and the size tool (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi).
CC, SIZE = "arm-none-eabi-gcc", "arm-none-eabi-size"
#: The core: Cortex-M4, Thumb-2, FPv4-SP single-precision FPU, floats passed in FPU registers.
CPU_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
#: How NAME.c is compiled for the target; the tests add -Werror. One section per function,
#: so that a firmware linked with --gc-sections keeps only the functions it calls.
CFLAGS = ("-O2", "-std=c99", "-ffunction-sections", "-fdata-sections", "-Wall", "-Wextra", "-Wpedantic")
#: Linking a program for QEMU: the board's memory map, newlib-nano with semihosting, printf of floats.
LINKER_SCRIPT = "mps2_an386.ld"
LDFLAGS = ("-T", LINKER_SCRIPT, "--specs=nano.specs", "--specs=rdimon.specs", "-u", "_printf_float")
#: The board (Arm MPS2 with the AN386 Cortex-M4 image); append the .elf to run.
QEMU = ("qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-kernel")


@dataclass(frozen=True)
class Board:
    """A Cortex-M core with its FPU and the QEMU board that emulates it: one entry of
    :data:`BOARDS` is one target (``rftc generate --target NAME``, ``rftc verify --target NAME``).

    The MPS2 boards share the memory map of the linker script (4 MiB of code at 0,
    4 MiB of data at 0x20000000) and the 25 MHz processor clock of SysTick."""

    target: str  # the target's name
    core: str  # for people: the core and its FPU
    short: str  # the core in a few words
    cpu_flags: tuple[str, ...]
    machine: str  # QEMU's -M
    image: str  # the board's FPGA image, for people
    linker_script: str
    cc: str = CC
    size: str = SIZE
    cflags: tuple[str, ...] = CFLAGS

    @property
    def ldflags(self) -> tuple[str, ...]:
        return ("-T", self.linker_script, *LDFLAGS[2:])

    @property
    def qemu(self) -> tuple[str, ...]:
        """QEMU with the board and semihosting, without a console (append the options to run)."""
        return ("qemu-system-arm", "-M", self.machine, "-display", "none", "-monitor", "none", "-serial", "none", "-semihosting")

    @property
    def qemu_run(self) -> tuple[str, ...]:
        """QEMU for a program whose semihosted printf goes to the terminal; append the .elf."""
        return ("qemu-system-arm", "-M", self.machine, "-nographic", "-semihosting", "-kernel")


#: The boards, by target name: one entry is one target (the templates are shared).
BOARDS: dict[str, Board] = {
    b.target: b
    for b in (
        Board("cortex-m4f", "Cortex-M4, FPv4-SP (single-precision FPU)", "Cortex-M4F", CPU_FLAGS, "mps2-an386", "AN386 Cortex-M4 image", LINKER_SCRIPT),
        Board(
            "cortex-m7",
            "Cortex-M7, FPv5-D16 (double-precision FPU)",
            "Cortex-M7",
            ("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16"),
            "mps2-an500",
            "AN500 Cortex-M7 image",
            "mps2_an500.ld",
        ),
    )
}


def _context(board: Board) -> Callable[[Design], Mapping[str, object]]:
    def context(design: Design) -> Mapping[str, object]:
        return {**asdict(render_context(design)), **_board_words(board)}

    return context


def _board_words(board: Board) -> dict[str, str]:
    return {
        "cc": board.cc,
        "size": board.size,
        "cpu_flags": " ".join(board.cpu_flags),
        "cflags": " ".join(board.cflags),
        "ldflags": " ".join(board.ldflags),
        "linker_script": board.linker_script,
        "qemu": " ".join(board.qemu_run),
        "machine": board.machine,
        "image": board.image,
        "core_short": board.short,
    }


def _joints_context(board: Board) -> Callable[[JointsDesign], Mapping[str, object]]:
    def context(design: JointsDesign) -> Mapping[str, object]:
        return {**c99_joints.render_context(design), **_board_words(board)}

    return context


def board_joint_target(board: Board) -> JointTarget:
    """The multi-joint form of a board's target: the multi-joint C99 (``c99_joints``), its
    example, the cross build and the QEMU board, as for one joint."""
    return JointTarget(
        name=board.target,
        templates="cortex_m4f",
        artifacts=(
            ("joints.h.jinja", "{name}.h"),
            ("joints.c.jinja", "{name}.c"),
            ("joints_example.c.jinja", "example_main.c"),
            ("startup.c.jinja", "startup.c"),
            ("linker_script.ld.jinja", board.linker_script),
            ("makefile.mk.jinja", "Makefile"),
        ),
        context=_joints_context(board),
    )


def board_target(board: Board) -> Target:
    """The target of one board: the C99 controller, its cross build and its QEMU board."""
    return Target(
        name=board.target,
        templates="cortex_m4f",
        artifacts=(
            ("controller.h.jinja", "{name}.h"),
            ("controller.c.jinja", "{name}.c"),
            ("example_main.c.jinja", "example_main.c"),
            ("startup.c.jinja", "startup.c"),
            ("linker_script.ld.jinja", board.linker_script),
            ("makefile.mk.jinja", "Makefile"),
        ),
        context=_context(board),
        printer=C99Printer,
        strict_flags=(*board.cpu_flags, *board.cflags, *EXTRA_WARNINGS, "-Werror"),
        state_layout=STATE_LAYOUT,
    )


#: every board's target (the registry reads TARGETS); TARGET is the Cortex-M4F's
TARGETS = tuple(board_target(b) for b in BOARDS.values())
TARGET = TARGETS[0]
#: every board's multi-joint form (``rftc.designer.targets.get_joint_target``)
JOINT_TARGETS = tuple(board_joint_target(b) for b in BOARDS.values())
