"""Run the compiled C: replay of recorded samples and the closed loop around the plant.

Each run is one ctypes call into the driver's loop (``verification/cdriver.py``) with
numpy buffers, so the per-sample cost is the C's own.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

import numpy as np

from designer.errors import CheckFailed
from verification.cbuild import CLibrary
from verification.closedloop import Signals, Trajectory
from verification.plants import Plant

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray) -> ctypes._Pointer:
    return a.ctypes.data_as(_DOUBLE_P)


def _c_array(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


@dataclass(frozen=True)
class Replay:
    """The C's answers to recorded samples: u_k, x̂_k (before sample k), fault flag."""

    u: np.ndarray
    xhat: np.ndarray
    fault: np.ndarray
    seconds: float


def replay(lib: CLibrary, y: np.ndarray, r: np.ndarray) -> Replay:
    """Feed y_k and r_k (K, n+1) to ``<prefix>_step`` sample by sample, in C."""
    samples = y.shape[0]
    if r.shape != (samples, lib.n + 1):
        raise ValueError(f"replay: r must be ({samples}, {lib.n + 1}), got {r.shape}")
    y, r = _c_array(y), _c_array(r)
    u, xhat = np.empty(samples), np.empty((samples, lib.nx))
    fault = np.empty(samples, dtype=np.intc)
    fn = lib.lib.rftc_replay
    fn.restype = None
    start = time.perf_counter()
    fn(ctypes.c_long(samples), _ptr(y), _ptr(r), _ptr(u), _ptr(xhat), fault.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
    return Replay(u, xhat, fault, time.perf_counter() - start)


def c_closed_loop(lib: CLibrary, plant: Plant, signals: Signals) -> Trajectory:
    """The closed loop with the compiled controller and the CasADi-generated plant."""
    if lib.plant != plant.model:
        raise ValueError("c_closed_loop: the library was built for another plant model")
    samples, nx = signals.samples, plant.model.nx
    if signals.r.shape[1] != lib.n + 1:
        raise ValueError(f"reference needs r..r^({lib.n}), got {signals.r.shape[1]} columns")
    x0, p = _c_array(np.asarray(plant.x0)), _c_array(np.asarray(plant.params))
    t, r, load = _c_array(signals.t), _c_array(signals.r), _c_array(signals.load)
    x, xhat = np.empty((samples, nx)), np.empty((samples, lib.nx))
    y, u = np.empty(samples), np.empty(samples)
    fn = lib.lib.rftc_closed_loop
    fn.restype = ctypes.c_int
    start = time.perf_counter()
    status = fn(ctypes.c_long(samples), _ptr(x0), _ptr(t), _ptr(r), _ptr(load), _ptr(p), _ptr(x), _ptr(xhat), _ptr(y), _ptr(u))
    seconds = time.perf_counter() - start
    if status != 0:
        raise CheckFailed("C closed loop: the plant step failed or memory ran out")
    return Trajectory(t=signals.t, r=signals.r, x=x, xhat=xhat, y=y, u=u, n=lib.n, seconds=seconds)
