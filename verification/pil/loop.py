"""Processor-in-the-loop runs: the controller on the board (``pil_board``), the plant on the host.

Three runs, each the host check of the same name with the board computing the steps:

- :func:`board_replay_sync`: before each sample the board's state is set to the
  reference's (the one-sample replay, ``c_loop.replay_sync``);
- :func:`board_replay`: the board runs its own x̂ from init on recorded (y_k, r_k);
- :func:`board_closed_loop`: the closed loop. The plant and the sensor are the host C
  closed loop's own (CasADi's generated C of the reference's plant, ``cdriver``), in the
  same sample order; where the host loop calls ``NAME_step`` this one sends y_k (and r_k)
  to the board and waits for u_k. So the two loops differ only in what computes the step.

Each answer carries the SysTick ticks of the step (``pil_board``): the instructions per
step over the whole run.
"""

from __future__ import annotations

import ctypes
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rftc.designer.errors import CheckFailed
from rftc.verification.harness.build import compile_shared, plant_object
from rftc.verification.harness.driver import sensor_line_source
from rftc.verification.harness.loop import Replay, states_before
from rftc.verification.pil.board import CALIBRATION_INSTRUCTIONS, Firmware, Session, hex_double, session
from rftc.verification.plants.model import Plant
from rftc.verification.reference.loop import Signals, Trajectory

#: samples sent before their answers are read in a replay (a chunk's lines fit a pipe's buffer)
CHUNK = 200

_LOOP_C = r"""/* rftc PIL: the host side of the loop (verification/pil/loop.py; test harness). */
#include <stdlib.h>
#include "rftc_plant.h"
#define PNX @PNX@
@SENSOR_LINE@
typedef int (*rftc_exchange)(long k, double y, double *u);

/* The loop of cdriver's rftc_closed_loop with the step replaced by exchange(k, y, &u):
   the board's answer. Returns 0, or 1 when a CasADi function, the memory or the exchange fails. */
int rftc_pil_loop(long samples, const double *x0, const double *t, const double *load, const double *noise,
                  const double *p, double *x_out, double *y_out, double *u_out, rftc_exchange exchange)
{
    casadi_int na, nr, niw, nw;
    const casadi_real **arg;
    casadi_real **res, *w, x[PNX], xn[PNX], y, u, tk, lk, line[DELAY + 1][CH];
    casadi_int *iw;
    long k;
    int j, status = 0;
    rftc_work(&na, &nr, &niw, &nw);
    arg = malloc(sizeof(*arg) * (size_t)(na + 1));
    res = malloc(sizeof(*res) * (size_t)(nr + 1));
    iw = malloc(sizeof(*iw) * (size_t)(niw + 1));
    w = malloc(sizeof(*w) * (size_t)(nw + 1));
    if (!arg || !res || !iw || !w) { status = 1; goto done; }
    for (j = 0; j < PNX; ++j) x[j] = x0[j];
    for (k = 0; k < samples; ++k) {
        if (rftc_read(k, x, noise + k, p, line, arg, res, iw, w, &y)) { status = 1; goto done; }
        for (j = 0; j < PNX; ++j) x_out[k * PNX + j] = x[j];
        y_out[k] = y;
        if (exchange(k, y, &u)) { status = 1; goto done; }
        u_out[k] = u;
        tk = t[k]; lk = load[k];
        arg[0] = x; arg[1] = &u; arg[2] = &tk; arg[3] = &lk; arg[4] = p; res[0] = xn;
        if (rftc_plant(arg, res, iw, w, 0)) { status = 1; goto done; }
        for (j = 0; j < PNX; ++j) x[j] = xn[j];
    }
done:
    free(arg); free(res); free(iw); free(w);
    return status;
}
"""

_EXCHANGE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_long, ctypes.c_double, ctypes.POINTER(ctypes.c_double))
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@dataclass(frozen=True)
class BoardRun:
    """The board's answers over a run: u_k, x̂ (as ``c_loop.Replay`` records it), fault,
    and the instructions of every step; ``seconds`` the run's wall time."""

    replay: Replay
    instructions: np.ndarray
    seconds: float

    @property
    def samples_per_second(self) -> float:
        return self.replay.u.size / self.seconds if self.seconds > 0 else float("inf")


class _Answers:
    """Parses the board's answers (``s``: u, x̂, fault, ticks; ``i``: x̂) into arrays."""

    def __init__(self, firmware: Firmware, samples: int) -> None:
        scalar = firmware.design.spec.codegen.scalar
        self.word, self.real = (np.uint32, np.float32) if scalar == "float" else (np.uint64, np.float64)
        self.nx = firmware.design.N
        self.u, self.xhat = np.empty(samples), np.empty((samples, self.nx))
        self.fault, self.ticks = np.empty(samples, dtype=np.intc), np.empty(samples)

    def _reals(self, words: list[str]) -> np.ndarray:
        return np.array([int(w, 16) for w in words], dtype=self.word).view(self.real).astype(float)

    def state(self, line: str) -> np.ndarray:
        return self._reals(line.split())

    def step(self, k: int, line: str) -> None:
        cells = line.split()
        values = self._reals(cells[: 1 + self.nx])
        self.u[k], self.xhat[k] = values[0], values[1:]
        self.fault[k], self.ticks[k] = int(cells[-2], 16), int(cells[-1], 16)


def _factor(board: Session) -> float:
    """Instructions per SysTick tick, measured on the calibration loop."""
    board.send("c\n")
    return CALIBRATION_INSTRUCTIONS / int(board.line(), 16)


def _rows(r: np.ndarray) -> list[str]:
    words = hex_double(r.ravel())
    width = r.shape[1]
    return [" ".join(words[k * width : (k + 1) * width]) for k in range(r.shape[0])]


def _steps(board: Session, answers: _Answers, commands: list[str]) -> None:
    """Send the commands (each ending in one ``s``) in chunks, reading each chunk's answers."""
    for start in range(0, len(commands), CHUNK):
        chunk = commands[start : start + CHUNK]
        board.send("".join(chunk))
        for k in range(start, start + len(chunk)):
            answers.step(k, board.line())


def board_replay(firmware: Firmware, y: np.ndarray, r: np.ndarray) -> BoardRun:
    """The free-running replay of (y_k, r_k) on the board, recorded as ``c_loop.replay`` does."""
    samples = y.size
    answers = _Answers(firmware, samples)
    ys, rows = hex_double(y), _rows(r)
    start = time.perf_counter()
    with session(firmware) as board:
        factor = _factor(board)
        board.send(f"i {ys[0]}\n")
        init = answers.state(board.line())
        _steps(board, answers, [f"s {ys[k]} {rows[k]}\n" for k in range(samples)])
    seconds = time.perf_counter() - start
    xhat = answers.xhat if firmware.law_after_observe else np.vstack([init, answers.xhat[:-1]])
    return BoardRun(Replay(answers.u, xhat, answers.fault, seconds), answers.ticks * factor, seconds)


def board_replay_sync(firmware: Firmware, y: np.ndarray, r: np.ndarray, xhat: np.ndarray, u: np.ndarray) -> BoardRun:
    """The one-sample replay on the board (``c_loop.replay_sync``): the state set to the
    reference's before every sample; x̂ after each sample and ``before`` as there."""
    samples = y.size
    answers = _Answers(firmware, samples)
    before = states_before(xhat, float(y[0]), firmware.law_after_observe)
    u_prev = np.concatenate([[0.0], u[:-1]])
    ys, rows = hex_double(y), _rows(r)
    states = _rows(np.column_stack([before, u_prev]))
    start = time.perf_counter()
    with session(firmware) as board:
        factor = _factor(board)
        board.send(f"i {ys[0]}\n")
        board.line()
        _steps(board, answers, [f"x {states[k]}\ns {ys[k]} {rows[k]}\n" for k in range(samples)])
    seconds = time.perf_counter() - start
    return BoardRun(Replay(answers.u, answers.xhat, np.zeros(samples, dtype=np.intc), seconds, before), answers.ticks * factor, seconds)


class _HostPlant:
    """The host side of the closed loop: plant and sensor C with ``rftc_pil_loop``, loaded here."""

    def __init__(self, plant: Plant) -> None:
        obj, plant_dir = plant_object(plant.model)
        text = _LOOP_C.replace("@SENSOR_LINE@", sensor_line_source(1, plant.model.sensor.delay)).replace("@PNX@", str(plant.model.nx))
        with tempfile.TemporaryDirectory(prefix="rftc-pil-") as tmp:
            source = Path(tmp) / "rftc_pil_loop.c"
            source.write_text(text)
            lib = compile_shared([source, obj], [Path(tmp), plant_dir], Path(tmp) / "librftc_pil.so")
            self.lib = ctypes.CDLL(str(lib))
        self.fn = self.lib.rftc_pil_loop
        self.fn.restype = ctypes.c_int


def board_closed_loop(firmware: Firmware, plant: Plant, signals: Signals) -> tuple[Trajectory, BoardRun]:
    """The closed loop with the controller on the board and the plant on the host.

    Returns the trajectory (as ``c_loop.c_closed_loop`` records it) and the board's run."""
    samples, nx = signals.samples, plant.model.nx
    host = _HostPlant(plant)
    answers = _Answers(firmware, samples)
    rows = _rows(signals.r)
    failure: list[BaseException] = []
    init: list[np.ndarray] = []

    def exchange(k: int, y: float, u: ctypes._Pointer) -> int:
        try:
            word = hex_double(np.array([y]))[0]
            if k == 0:
                board.send(f"i {word}\n")
                init.append(answers.state(board.line()))
            board.send(f"s {word} {rows[k]}\n")
            answers.step(k, board.line())
            u[0] = answers.u[k]
            return 0
        except BaseException as exc:  # noqa: BLE001 - ctypes cannot carry it; re-raised below
            failure.append(exc)
            return 1

    def c_array(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float64)

    x0, p = c_array(np.asarray(plant.x0)), c_array(np.asarray(plant.params))
    t, load, noise = c_array(signals.t), c_array(signals.load), c_array(signals.nu)
    x, y, u = np.empty((samples, nx)), np.empty(samples), np.empty(samples)
    callback = _EXCHANGE(exchange)
    ptr = [a.ctypes.data_as(_DOUBLE_P) for a in (x0, t, load, noise, p, x, y, u)]
    start = time.perf_counter()
    with session(firmware) as board:
        factor = _factor(board)
        status = host.fn(ctypes.c_long(samples), *ptr, callback)
    seconds = time.perf_counter() - start
    if failure:
        raise failure[0]
    if status != 0:
        raise CheckFailed("PIL closed loop: the plant step failed or memory ran out")
    xhat = answers.xhat if firmware.law_after_observe else np.vstack([init[0], answers.xhat[:-1]])
    traj = Trajectory(t=signals.t, r=signals.r, x=x, xhat=xhat, y=y, u=u, output=plant.true_output(x), n=firmware.design.n, seconds=seconds)
    return traj, BoardRun(Replay(answers.u, xhat, answers.fault, seconds), answers.ticks * factor, seconds)
