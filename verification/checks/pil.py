"""The checks of ``rftc verify --target cortex-m4f``: the C on the emulated board.

The board runs the C under test (``pil_board``) through the host checks that catch the
planted faults of tests/mutants.py, now with its own compiler and libm: the one-sample
and free-running replays (the host's tolerances, ``checks.replay_rows``) and the closed
loop against the reference (the host's tolerance and band). One row is the board's own:
its closed loop against the host C's closed loop, held to the bound ``pil_bound``
derives (what the two libms' powers can make of the loop). Information rows: the
instructions per step over the closed loop (mean and max) and the samples per second.

Each run on the board is in a forked child (``c_child``) with a CPU time limit of
PIL_BASE_SECONDS + PIL_SECONDS_PER_SAMPLE per sample, counting the QEMU (and the cross
compiler) the child runs: a step that never returns (the endless loop of a bad C, or a hard
fault, whose handler spins) is one failed check.
"""

from __future__ import annotations

import ctypes
import tempfile
import time
from pathlib import Path

import numpy as np

from rftc.designer.design import Design
from rftc.designer.targets.cortex_m4f.target import Board
from rftc.verification.checks.verify import Check, Tolerances, VerificationReport, _row, _within_spread, replay_rows
from rftc.verification.experiments import Experiment, error_band
from rftc.verification.harness.child import run_in_child
from rftc.verification.pil.board import build_firmware
from rftc.verification.pil.bound import libm_spread, loop_bound
from rftc.verification.pil.loop import BoardRun, board_closed_loop, board_replay, board_replay_sync
from rftc.verification.plants.model import Plant
from rftc.verification.reference.loop import Signals, Trajectory
from rftc.verification.reference.roundoff import Spread, band_deviation, max_rel

PIL_BASE_SECONDS = 60.0
PIL_SECONDS_PER_SAMPLE = 1e-2  # 100 samples/s; measured 540 (double on the M4F, software double) to 4800 at loads of 15-28 on 2 cores


class _BoardOrder:
    """The ``checks.Order`` of a board's runs: the design's sample order and real type."""

    def __init__(self, design: Design, law_after_observe: bool) -> None:
        self.law_after_observe = law_after_observe
        self.real = ctypes.c_float if design.spec.codegen.scalar == "float" else ctypes.c_double


def pil_time_limit(samples: int) -> float:
    return PIL_BASE_SECONDS + PIL_SECONDS_PER_SAMPLE * samples


def board_checks(
    design: Design,
    c_dir: Path,
    board: Board,
    exp: Experiment,
    plant: Plant,
    signals: Signals,
    ref: Trajectory,
    host: Trajectory,
    tol: Tolerances,
    spread: Spread,
    report: VerificationReport,
    time_limit: float | None = None,
) -> None:
    """Append the board's rows to ``report`` (``host``: the host C's closed loop)."""
    name, prefix = design.name, f"{board.target}: "
    seconds = pil_time_limit(ref.y.size) if time_limit is None else time_limit
    with tempfile.TemporaryDirectory(prefix="rftc-pil-") as tmp:
        start = time.perf_counter()
        firmware = run_in_child(f"{name}: {prefix}cross build", seconds, lambda: build_firmware(design, board, Path(tmp) / "fw", c_dir))
        report.timings[f"{board.target} build"] = time.perf_counter() - start
        sync = run_in_child(f"{name}: check '{prefix}replay'", seconds, lambda: board_replay_sync(firmware, ref.y, ref.r, ref.xhat, ref.u))
        free = run_in_child(f"{name}: check '{prefix}replay'", seconds, lambda: board_replay(firmware, ref.y, ref.r))
        loop, run = run_in_child(f"{name}: check '{prefix}closed loop'", seconds, lambda: board_closed_loop(firmware, plant, signals))
    report.timings[f"{board.target} closed loop"] = run.seconds
    order = _BoardOrder(design, firmware.law_after_observe)
    report.checks += replay_rows(design, order, sync.replay, free.replay, ref, tol, spread, prefix)
    sym, channel = exp.channel.symbol, exp.channel
    report.bands[f"C on {board.target}"] = error_band(loop, exp.band_window, channel)
    unit = f"{channel.model_unit}; " if channel.model_unit else ""
    report.checks += [
        _within_spread(
            name,
            f"{prefix}closed loop max|{sym}_C - {sym}_ref|",
            float(max_rel(loop.output, ref.output, 1.0)),
            tol.trajectory,
            f"{unit}ideal sensor",
            lambda: spread.closed_loop,
        ),
        _within_spread(
            name,
            f"{prefix}closed loop error band",
            band_deviation(report.bands["reference"], report.bands[f"C on {board.target}"]),
            tol.band,
            f"rel.; t in [{exp.band_window[0]:g}, {exp.band_window[1]:g}] s",
            lambda: spread.error_band,
        ),
        host_agreement(design, plant, signals, loop, host, prefix),
        instructions_row(name, prefix, run),
    ]


def host_agreement(design: Design, plant: Plant, signals: Signals, loop: Trajectory, host: Trajectory, prefix: str) -> Check:
    """The board's closed loop against the host C's, within ``pil_bound``'s bound."""
    spread = libm_spread(design, plant, signals, host)
    bound = loop_bound(design, spread, host)
    dev = float(np.abs(loop.output - host.output).max()) if np.isfinite(loop.output).all() else float("inf")
    note = f"bound {bound:.1e}: 20x the host loop with pow moved 2 ulp ({spread.size} seeds, max {spread.max():.1e})"
    return _row(design.name, f"{prefix}closed loop vs the host C's", dev, bound, note)


def instructions_row(name: str, prefix: str, run: BoardRun) -> Check:
    """Information: instructions per step over the closed loop (mean; max in the note)."""
    ins = run.instructions
    note = f"mean {ins.mean():.0f}, max {ins.max():.0f} (+-40) over {ins.size} steps; {run.samples_per_second:.0f} samples/s"
    return _row(name, f"{prefix}instructions per step", float(ins.mean()), None, note)
