"""Run the compiled C: replay of recorded samples and the closed loop around the plant.

Each run is one ctypes call into the driver's loop (``verification/harness/driver.py``) with
numpy buffers, so the per-sample cost is the C's own.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

import numpy as np

from rftc.designer.errors import CheckFailed
from rftc.verification.harness.build import CLibrary
from rftc.verification.plants.model import Plant
from rftc.verification.reference.loop import Signals, Trajectory

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray) -> ctypes._Pointer:
    return a.ctypes.data_as(_DOUBLE_P)


def _c_array(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


@dataclass(frozen=True)
class Replay:
    """The C's answers to recorded samples: u_k, x̂ (the estimate the law used in sample k;
    for :func:`replay_sync` the state after sample k), fault flag; ``before`` (one-sample
    replay only) the state each sample started from."""

    u: np.ndarray
    xhat: np.ndarray
    fault: np.ndarray
    seconds: float
    before: np.ndarray | None = None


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


def states_before(xhat: np.ndarray, y0: float, law_after_observe: bool) -> np.ndarray:
    """The controller's x̂ before each sample k, from the estimates a run's law used.

    Predictor order: x̂_k itself. Current order: the previous sample's x̂_{k−1}, and
    before sample 0 the state of init(y_0), (y_0, 0, …, 0).
    """
    if not law_after_observe:
        return xhat
    start = np.zeros((1, xhat.shape[1]))
    start[0, 0] = y0
    return np.vstack([start, xhat[:-1]])


def replay_sync(lib: CLibrary, y: np.ndarray, r: np.ndarray, xhat: np.ndarray, u: np.ndarray) -> Replay:
    """One-sample replay: before each sample the C state is set to the reference's.

    Args:
        y, r: the reference run's measurements and reference derivatives.
        xhat: the estimates the reference's law used (K, NX); u: its applied u_k (K,).

    Returns:
        u_k from the C, in ``xhat`` the C's state after sample k and in ``before`` the
        state it started from (:func:`states_before`, in the library's sample order).
    """
    samples = y.shape[0]
    if r.shape != (samples, lib.n + 1) or xhat.shape != (samples, lib.nx) or u.shape != (samples,):
        raise ValueError("replay_sync: y, r, xhat and u must cover the same samples")
    u_prev = np.concatenate([[0.0], u[:-1]])  # the last applied input before sample k
    before = _c_array(states_before(xhat, float(y[0]), lib.law_after_observe))
    y, r, u_prev = _c_array(y), _c_array(r), _c_array(u_prev)
    u_out, x_next = np.empty(samples), np.empty((samples, lib.nx))
    fn = lib.lib.rftc_replay_sync
    fn.restype = None
    start = time.perf_counter()
    fn(ctypes.c_long(samples), _ptr(y), _ptr(r), _ptr(before), _ptr(u_prev), _ptr(u_out), _ptr(x_next))
    return Replay(u_out, x_next, np.zeros(samples, dtype=np.intc), time.perf_counter() - start, before)


def c_closed_loop(lib: CLibrary, plant: Plant, signals: Signals) -> Trajectory:
    """The closed loop with the compiled controller and the CasADi-generated plant."""
    if lib.plant != plant.model:
        raise ValueError("c_closed_loop: the library was built for another plant model")
    samples, nx = signals.samples, plant.model.nx
    if signals.r.shape[1] != lib.n + 1:
        raise ValueError(f"reference needs r..r^({lib.n}), got {signals.r.shape[1]} columns")
    x0, p = _c_array(np.asarray(plant.x0)), _c_array(np.asarray(plant.params))
    t, r, load, noise = _c_array(signals.t), _c_array(signals.r), _c_array(signals.load), _c_array(signals.nu)
    x, xhat = np.empty((samples, nx)), np.empty((samples, lib.nx))
    y, u = np.empty(samples), np.empty(samples)
    fn = lib.lib.rftc_closed_loop
    fn.restype = ctypes.c_int
    start = time.perf_counter()
    status = fn(ctypes.c_long(samples), _ptr(x0), _ptr(t), _ptr(r), _ptr(load), _ptr(noise), _ptr(p), _ptr(x), _ptr(xhat), _ptr(y), _ptr(u))
    seconds = time.perf_counter() - start
    if status != 0:
        raise CheckFailed("C closed loop: the plant step failed or memory ran out")
    return Trajectory(t=signals.t, r=signals.r, x=x, xhat=xhat, y=y, u=u, output=plant.true_output(x), n=lib.n, seconds=seconds)


def c_measure(lib: CLibrary, plant: Plant, x: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The compiled sensor (with its delay line) on recorded states ``x`` (K, nx) and draws ``noise`` (K,)."""
    if lib.plant != plant.model:
        raise ValueError("c_measure: the library was built for another plant model")
    samples = x.shape[0]
    if x.shape != (samples, plant.model.nx) or noise.shape != (samples,):
        raise ValueError("c_measure: x must be (K, nx) and noise (K,)")
    y = np.empty(samples)
    fn = lib.lib.rftc_measure
    fn.restype = ctypes.c_int
    if fn(ctypes.c_long(samples), _ptr(_c_array(x)), _ptr(_c_array(noise)), _ptr(_c_array(np.asarray(plant.params))), _ptr(y)) != 0:
        raise CheckFailed("C sensor: the CasADi sensor failed or memory ran out")
    return y
