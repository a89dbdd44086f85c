"""Processor-in-the-loop for J joints: the multi-joint C on the board (``pil_board``'s
QEMU session and transport), replayed on recorded (y_k, r_k).

:data:`MAIN` is ``pil_board.MAIN``'s command loop for the multi-joint API: ``i Y_0 …
Y_{J−1}`` (init; answers x̂), ``x X_0 … X_{NX−1} U_0 … U_{J−1}`` (set x̂ and the last
torques, fault 0; no answer), ``s Y_0 … Y_{J−1} R_0 … R_{J(N+1)−1}`` (one step; answers
τ, x̂, fault and the SysTick ticks), ``c`` (calibration), ``q``. Numbers cross as the bits
of a double (host to board) or of ``NAME_real`` (board to host).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rftc.designer.joints import JointsDesign
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.verification.pil.board import CALIBRATION_INSTRUCTIONS, Session, compile_unit, hex_double, run_tool, session, write_target_files
from rftc.verification.pil.board import MAIN as SINGLE_MAIN

#: the single joint's helpers (reading, writing, SysTick), then the multi-joint command loop
MAIN = (
    SINGLE_MAIN[: SINGLE_MAIN.index("int main(void)")]
    + r"""int main(void)
{
    @P@_state s;
    @P@_real r[@U@_J * (@U@_N + 1)], y[@U@_J], tau[@U@_J];
    uint32_t a, b;
    int c, j;
    in_fd = open("to_board", O_RDONLY);
    out_fd = open("from_board", O_WRONLY);
    if (in_fd < 0 || out_fd < 0) return 1;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5;
    memset(&s, 0, sizeof s);
    for (;;) {
        c = next_char();
        if (c == 'i') {
            for (j = 0; j < @U@_J; ++j) y[j] = (@P@_real)next_double();
            @P@_init(&s, y);
            put_state(&s);
            flush_line();
        } else if (c == 'x') {
            for (j = 0; j < @U@_NX; ++j) s.xhat[j] = (@P@_real)next_double();
            for (j = 0; j < @U@_J; ++j) s.u[j] = (@P@_real)next_double();
            s.fault = 0;
        } else if (c == 's') {
            for (j = 0; j < @U@_J; ++j) y[j] = (@P@_real)next_double();
            for (j = 0; j < @U@_J * (@U@_N + 1); ++j) r[j] = (@P@_real)next_double();
            a = SYST_CVR;
            @P@_step(&s, y, r, tau);
            b = SYST_CVR;
            for (j = 0; j < @U@_J; ++j) put_real(tau[j]);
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
)


@dataclass(frozen=True)
class JointsFirmware:
    """The PIL program of one multi-joint design on one board, built in ``folder``."""

    board: Board
    design: JointsDesign
    folder: Path
    elf: Path


@dataclass(frozen=True)
class JointsBoardRun:
    """The board's answers: τ (K×J), x̂ after each sample (K×NX), fault, instructions per step."""

    tau: np.ndarray
    xhat: np.ndarray
    fault: np.ndarray
    instructions: np.ndarray
    seconds: float


def build_joints_firmware(design: JointsDesign, board: Board, folder: Path, c_dir: Path | None = None) -> JointsFirmware:
    """Cross-compile the multi-joint C (from ``c_dir``, else generated) with :data:`MAIN`."""
    folder.mkdir(parents=True, exist_ok=True)
    write_target_files(design, board, folder, c_dir)
    name = design.name
    (folder / "pil_main.c").write_text(MAIN.replace("@P@", name).replace("@U@", name.upper()))
    objects = [compile_unit(board, folder, f) for f in (f"{name}.c", "pil_main.c", "startup.c")]
    elf = folder / "pil.elf"
    run_tool([board.cc, *board.cpu_flags, *(o.name for o in objects), *board.ldflags, "-lm", "-o", elf.name], folder)
    return JointsFirmware(board, design, folder, elf)


def board_joints_replay(firmware: JointsFirmware, y: np.ndarray, r: np.ndarray, before: tuple[np.ndarray, np.ndarray] | None = None) -> JointsBoardRun:
    """``y`` (K×J), ``r`` (K×J×(N+1)) on the board: free-running from init, or with
    ``before`` = (x̂ K×NX, u K×J) the state set before every sample (the one-sample replay)."""
    design = firmware.design
    big_j, samples = design.J, y.shape[0]
    nx = sum(d.N for d in design.joints)
    word, real = (np.uint32, np.float32) if design.joints[0].spec.codegen.scalar == "float" else (np.uint64, np.float64)
    tau, xhat = np.empty((samples, big_j)), np.empty((samples, nx))
    fault, ticks = np.empty(samples, dtype=np.intc), np.empty(samples)
    start = time.perf_counter()
    with session(firmware) as board:
        board.send("c\n")
        factor = CALIBRATION_INSTRUCTIONS / int(board.line(), 16)
        board.send(f"i {' '.join(hex_double(y[0]))}\n")
        board.line()
        for k0 in range(0, samples, 100):
            ks = range(k0, min(samples, k0 + 100))
            lines = []
            for k in ks:
                if before is not None:
                    lines.append(f"x {' '.join(hex_double(np.concatenate([before[0][k], before[1][k]])))}\n")
                lines.append(f"s {' '.join(hex_double(y[k]))} {' '.join(hex_double(r[k].ravel()))}\n")
            board.send("".join(lines))
            for k in ks:
                cells = _answer(board)
                values = np.array([int(w, 16) for w in cells[: big_j + nx]], dtype=word).view(real).astype(float)
                tau[k], xhat[k] = values[:big_j], values[big_j:]
                fault[k], ticks[k] = int(cells[-2], 16), int(cells[-1], 16)
    return JointsBoardRun(tau, xhat, fault, ticks * factor, time.perf_counter() - start)


def _answer(board: Session) -> list[str]:
    return board.line().split()
