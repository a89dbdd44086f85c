"""The controller on an emulated Cortex-M board (QEMU), talking to the host sample by sample.

Processor-in-the-loop (PIL, docs/targets-cortex-m.md): the target's own build of the
generated ``NAME.c`` (its cross compiler, flags, startup and linker script,
``rftc.designer.targets.cortex_m4f.target``) is linked with :data:`MAIN`, a small command loop,
and runs on the board the target names. The exchange is semihosting file I/O on two
named pipes in the run's folder: the board opens ``to_board`` and ``from_board`` (QEMU
runs there, so the names are relative), reads commands and answers one line each. A
read of a pipe blocks QEMU's processor until the host writes, which semihosting's
console does not (in QEMU 7.2 its SYS_READ and SYS_READC answer 0 when nothing has
arrived). Numbers cross as the hexadecimal bits of a double (host to board) or of
``NAME_real`` (board to host): nothing is rounded by the transport.

Commands (one line each):

- ``i Y``: ``NAME_init(s, (real)Y)``; answers the state x̂.
- ``x X_0 … X_{NX−1} U``: set x̂, the last u, fault = 0 and x̂_0's low float to 0 (the
  one-sample replay starts every sample from the reference's state); no answer.
- ``s Y R_0 … R_N``: ``u = NAME_step(s, (real)Y, r)``; answers u, x̂, fault and the
  SysTick ticks the step took.
- ``c``: the ticks of a loop of CALIBRATION_INSTRUCTIONS instructions; ``q``: stop.

Instructions per step: QEMU runs with ``-icount shift=0`` (each instruction advances
virtual time by 1 ns, deterministically) and SysTick counts the board's 25 MHz processor
clock, so a tick is 40 instructions; ``c`` measures the factor. QEMU emulates neither
caches nor pipeline timing, nor the DWT cycle counter (reads of DWT_CYCCNT return 0):
these are instructions, not cycles. One step is resolved to one tick (±40 instructions);
the mean over a whole experiment is not (the counter's phase at a step's start varies).
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design
from rftc.designer.errors import CheckFailed
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.verification.harness.build import law_after_observe

#: instructions of the calibration loop: 1 + 1000 · (10 nop + subs + bne)
CALIBRATION_INSTRUCTIONS = 12001
#: seconds between looks at a QEMU that has not answered yet (it may have died)
_POLL = 1.0
#: deterministic virtual time: one instruction per nanosecond
ICOUNT: tuple[str, ...] = ("-icount", "shift=0")

MAIN = r"""/* rftc processor-in-the-loop command loop (verification/pil/board.py; test harness). */
#include <fcntl.h>
#include <stdint.h>
#include <string.h>
#include <unistd.h>
#include "@P@.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static int in_fd, out_fd, in_len, in_pos, out_len;
static char in[4096], out[512];

static int next_char(void)
{
    if (in_pos == in_len) {
        int got = read(in_fd, in, sizeof in);
        if (got <= 0) return -1;
        in_len = got;
        in_pos = 0;
    }
    return (unsigned char)in[in_pos++];
}

/* the next word of hexadecimal digits: the bits of a double */
static double next_double(void)
{
    uint64_t w = 0;
    double v;
    int c = next_char();
    while (c == ' ') c = next_char();
    while ((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f')) {
        w = (w << 4) | (uint64_t)(c <= '9' ? c - '0' : c - 'a' + 10);
        c = next_char();
    }
    memcpy(&v, &w, sizeof v);
    return v;
}

static void put_hex(uint64_t w, int digits)
{
    int i;
    out[out_len++] = ' ';
    for (i = digits - 1; i >= 0; --i) out[out_len++] = "0123456789abcdef"[(w >> (4 * i)) & 0xFu];
}

static void put_real(@P@_real v)
{
    uint64_t w = 0;
    uint32_t h;
    if (sizeof v == 8) memcpy(&w, &v, 8);
    else { memcpy(&h, &v, 4); w = h; }
    put_hex(w, 2 * (int)sizeof v);
}

static void put_state(const @P@_state *s)
{
    int j;
    for (j = 0; j < @U@_NX; ++j) put_real(s->xhat[j]);
}

static void flush_line(void)
{
    out[out_len++] = '\n';
    (void)write(out_fd, out, (size_t)out_len);
    out_len = 0;
}

static uint32_t elapsed(uint32_t before, uint32_t after) { return (before - after) & 0xFFFFFFu; }

static void calibration_loop(void)
{
    __asm__ volatile("mov r0, #1000\n1:\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tsubs r0, r0, #1\n\tbne 1b"
                     ::: "r0", "cc");
}

int main(void)
{
    @P@_state s;
    @P@_real r[@U@_N + 1], u, y;
    uint32_t a, b;
    int c, j;
    in_fd = open("to_board", O_RDONLY);
    out_fd = open("from_board", O_WRONLY);
    if (in_fd < 0 || out_fd < 0) return 1;
    SYST_RVR = 0xFFFFFFu; /* a 24-bit down counter on the processor clock, no interrupt */
    SYST_CVR = 0;
    SYST_CSR = 5;
    memset(&s, 0, sizeof s);
    for (;;) {
        c = next_char();
        if (c == 'i') {
            @P@_init(&s, (@P@_real)next_double());
            put_state(&s);
            flush_line();
        } else if (c == 'x') {
            for (j = 0; j < @U@_NX; ++j) s.xhat[j] = (@P@_real)next_double();
            s.u = (@P@_real)next_double();
            s.fault = 0;
            s.xhat0_lo = 0;
        } else if (c == 's') {
            y = (@P@_real)next_double();
            for (j = 0; j <= @U@_N; ++j) r[j] = (@P@_real)next_double();
            a = SYST_CVR;
            u = @P@_step(&s, y, r);
            b = SYST_CVR;
            put_real(u);
            put_state(&s);
            put_hex((uint64_t)(unsigned)s.fault, 1);
            put_hex(elapsed(a, b), 6);
            flush_line();
        } else if (c == 'c') {
            a = SYST_CVR;
            calibration_loop();
            b = SYST_CVR;
            put_hex(elapsed(a, b), 6);
            flush_line();
        } else if (c == 'q' || c < 0) {
            return 0;
        }
    }
}
"""


def missing_tools(board: Board) -> list[str]:
    """What of the board's toolchain is not installed: the programs, and newlib."""
    missing = [tool for tool in (board.cc, board.size, board.qemu[0]) if shutil.which(tool) is None]
    if board.cc not in missing:
        found = subprocess.run([board.cc, "-print-file-name=rdimon.specs"], capture_output=True, text=True).stdout.strip()
        if not Path(found).is_absolute():
            missing.append("newlib (libnewlib-arm-none-eabi)")
    return missing


def run_tool(cmd: list[str], cwd: Path) -> str:
    """Run one tool of the cross build; a failure is a CheckFailed with its first error line."""
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if "error" in ln] or proc.stderr.splitlines() or ["(no output)"]
        raise CheckFailed(f"{cmd[0]} failed: {lines[0].strip()}")
    return proc.stdout


@dataclass(frozen=True)
class Firmware:
    """The PIL program of one design on one board, built in ``folder``."""

    board: Board
    design: Design
    folder: Path
    elf: Path

    @property
    def law_after_observe(self) -> bool:
        """The design's scheme takes the current sample order (``cbuild.law_after_observe``)."""
        return law_after_observe(self.design)


def write_target_files(design: Design, board: Board, folder: Path, c_dir: Path | None) -> None:
    """The target's files (startup, linker script) in ``folder``; ``NAME.h``/``NAME.c``
    from ``c_dir`` when given (the C under test), else generated."""
    for name, text in generate_files(design, board.target).items():
        (folder / name).write_text(text)
    if c_dir is not None:
        for ext in ("h", "c"):
            shutil.copyfile(c_dir / f"{design.name}.{ext}", folder / f"{design.name}.{ext}")


def compile_unit(board: Board, folder: Path, source: str, extra: tuple[str, ...] = ()) -> Path:
    """``folder/source`` compiled with the board's flags (and ``extra``) into an object."""
    obj = folder / (Path(source).stem + ".o")
    run_tool([board.cc, *board.cpu_flags, *board.cflags, *extra, "-iquote", ".", "-c", source, "-o", obj.name], folder)
    return obj


def build_firmware(design: Design, board: Board, folder: Path, c_dir: Path | None = None, extra: tuple[str, ...] = ()) -> Firmware:
    """Cross-compile the controller (from ``c_dir``, else generated) with :data:`MAIN` for
    ``board``; ``extra`` files of ``c_dir`` are copied too, and compiled when C."""
    folder.mkdir(parents=True, exist_ok=True)
    write_target_files(design, board, folder, c_dir)
    for file in extra:
        assert c_dir is not None
        shutil.copyfile(c_dir / file, folder / file)
    name = design.name
    (folder / "pil_main.c").write_text(MAIN.replace("@P@", name).replace("@U@", name.upper()))
    units = (f"{name}.c", "pil_main.c", "startup.c", *(f for f in extra if f.endswith(".c")))
    objects = [compile_unit(board, folder, f) for f in units]
    elf = folder / "pil.elf"
    run_tool([board.cc, *board.cpu_flags, *(o.name for o in objects), *board.ldflags, "-lm", "-o", elf.name], folder)
    return Firmware(board, design, folder, elf)


def hex_double(values: np.ndarray) -> list[str]:
    """The bits of each double as 16 hexadecimal digits."""
    return [f"{w:016x}" for w in np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)]


class Session:
    """One run of a firmware on its QEMU board: commands in, answer lines out."""

    def __init__(self, firmware: Firmware) -> None:
        self.firmware = firmware
        self._dir = Path(tempfile.mkdtemp(prefix="pil-", dir=firmware.folder))
        for pipe in ("to_board", "from_board"):
            os.mkfifo(self._dir / pipe)
        board = firmware.board
        self._errors = open(self._dir / "qemu.err", "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [*board.qemu, *ICOUNT, "-kernel", str(firmware.elf)],
            cwd=self._dir,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._errors,
        )
        # read-write opens of a FIFO never wait for the other end: QEMU may fail to start
        self._to = os.open(self._dir / "to_board", os.O_RDWR)
        self._from = os.open(self._dir / "from_board", os.O_RDWR)
        self._buffer = b""

    def send(self, text: str) -> None:
        data = text.encode()
        while data:
            data = data[os.write(self._to, data) :]

    def line(self) -> str:
        """The board's next answer line (without the newline)."""
        while b"\n" not in self._buffer:
            ready, _, _ = select.select([self._from], [], [], _POLL)
            if not ready:
                if self.proc.poll() is not None:
                    err = (self._dir / "qemu.err").read_text(errors="replace").strip()
                    raise CheckFailed(f"PIL: QEMU {self.firmware.board.machine} stopped ({self.proc.returncode}) {err}".strip())
                continue
            self._buffer += os.read(self._from, 1 << 16)
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line.decode()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.send("q\n")
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._errors.close()
        os.close(self._to)
        os.close(self._from)
        shutil.rmtree(self._dir, ignore_errors=True)


@contextlib.contextmanager
def session(firmware: Firmware) -> Iterator[Session]:
    s = Session(firmware)
    try:
        yield s
    finally:
        s.close()
