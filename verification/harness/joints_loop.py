"""Sampled-data loops for multi-joint controllers: references, a closed loop, the replay.

The closed loop holds τ over each period and integrates the plant q̈ = accel(q, q̇, τ, t)
by RK4 with ``substeps`` per period (the plant is smooth; the controller is not, so it
stays outside the integrator). The replay is sample-synchronous: at every sample the
reference starts from the C's own state, so a difference is that sample's alone and
does not compound (DESIGN.md §3).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rftc.verification.harness.joints import JointsLibrary
from rftc.verification.reference.law import ChannelsReference

Accel = Callable[[np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]


def sinusoids(amplitudes: list[float], frequencies: list[float], n: int, ts: float, samples: int) -> np.ndarray:
    """r[k, j, i] = d^i/dt^i A_j·sin(2π f_j t) at t = k·Ts: K×J×(n+1)."""
    t = np.arange(samples) * ts
    out = np.zeros((samples, len(amplitudes), n + 1))
    for j, (a, f) in enumerate(zip(amplitudes, frequencies)):
        w = 2 * math.pi * f
        for i in range(n + 1):
            out[:, j, i] = a * w**i * np.sin(w * t + i * math.pi / 2)
    return out


@dataclass(frozen=True)
class LoopRun:
    """q (K×J, the measured positions at each sample), τ (K×J), the reference r."""

    q: np.ndarray
    tau: np.ndarray
    r: np.ndarray

    @property
    def error(self) -> np.ndarray:
        return self.q - self.r[:, :, 0]


def closed_loop(step: Callable[[np.ndarray, np.ndarray], np.ndarray], accel: Accel, r: np.ndarray, ts: float, q0: np.ndarray, substeps: int = 4) -> LoopRun:
    """Run ``step(y_k, r_k) -> τ_k`` against the plant from rest at ``q0``."""
    samples, big_j = r.shape[0], r.shape[1]
    q, qd = np.array(q0, dtype=float), np.zeros(big_j)
    qs, taus = np.zeros((samples, big_j)), np.zeros((samples, big_j))
    h = ts / substeps
    for k in range(samples):
        qs[k] = q
        tau = np.asarray(step(q.copy(), r[k]), dtype=float)
        taus[k] = tau
        t = k * ts
        for i in range(substeps):
            tt = t + i * h

            def f(x: np.ndarray, v: np.ndarray, at: float, tau: np.ndarray = tau) -> tuple[np.ndarray, np.ndarray]:
                return v, accel(x, v, tau, at)

            k1 = f(q, qd, tt)
            k2 = f(q + h / 2 * k1[0], qd + h / 2 * k1[1], tt + h / 2)
            k3 = f(q + h / 2 * k2[0], qd + h / 2 * k2[1], tt + h / 2)
            k4 = f(q + h * k3[0], qd + h * k3[1], tt + h)
            q = q + h / 6 * (k1[0] + 2 * (k2[0] + k3[0]) + k4[0])
            qd = qd + h / 6 * (k1[1] + 2 * (k2[1] + k3[1]) + k4[1])
    return LoopRun(qs, taus, r)


def c_stepper(lib: JointsLibrary, q0: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    state = lib.init(q0)
    return lambda y, r: lib.step(state, y, r)


def reference_stepper(ref: ChannelsReference, q0: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    state = ref.initial(q0)
    return lambda y, r: ref.step(state, y, r)


@dataclass(frozen=True)
class ReplayResult:
    """Worst differences of the C from the reference over a replay, each relative to the
    largest magnitude the signal reached (τ per joint, x̂ per component)."""

    tau: float
    xhat: float
    samples: int
    worst_sample: int

    def passes(self, tol: float) -> bool:
        return self.tau <= tol and self.xhat <= tol


@dataclass(frozen=True)
class CRun:
    """The C run from init on recorded inputs: the state before each sample (x̂, u) and
    what the sample gave (τ, x̂ after it). Made in the child that runs the C; compared
    with the reference in the parent (:func:`compare`)."""

    xhat_before: np.ndarray  # K×NX
    u_before: np.ndarray  # K×J
    tau: np.ndarray  # K×J
    xhat: np.ndarray  # K×NX, after each sample


def c_run(lib: JointsLibrary, y: np.ndarray, r: np.ndarray) -> CRun:
    """``lib``'s step from init over recorded y (K×J), r (K×J×(n+1)), the inputs as the C reads them."""
    samples = y.shape[0]
    state = lib.init(y[0])
    out = CRun(np.zeros((samples, lib.nx)), np.zeros((samples, lib.J)), np.zeros((samples, lib.J)), np.zeros((samples, lib.nx)))
    for k in range(samples):
        out.xhat_before[k], out.u_before[k] = lib.xhat(state), state.u[:]
        out.tau[k] = lib.step(state, y[k], r[k])
        out.xhat[k] = lib.xhat(state)
    return out


def compare(ref: ChannelsReference, c: CRun, y: np.ndarray, r: np.ndarray, dtype: type = np.float64) -> ReplayResult:
    """Sample-synchronous replay: at every sample the reference starts from the C's own
    state, so a difference is that sample's alone and does not compound. The reference
    reads the inputs as the C does, rounded to its scalar type ``dtype``, so that what
    differs is the arithmetic and not the measurement (|e|^(kι+1) is steep at e = 0)."""
    y = y.astype(dtype).astype(float)
    r = r.astype(dtype).astype(float)
    samples = y.shape[0]
    taus_r, xs_r = np.zeros_like(c.tau), np.zeros_like(c.xhat)
    for k in range(samples):
        before = ref.state_from(c.xhat_before[k], c.u_before[k])
        taus_r[k] = ref.step(before, y[k], r[k])
        xs_r[k] = before.flat()
    tau_scale = np.maximum(np.max(np.abs(taus_r), axis=0), 1e-300)
    x_scale = np.maximum(np.max(np.abs(xs_r), axis=0), 1e-300)
    dtau = np.abs(c.tau - taus_r) / tau_scale
    dx = np.abs(c.xhat - xs_r) / x_scale
    worst = int(np.argmax(np.maximum(dtau.max(axis=1), dx.max(axis=1))))
    return ReplayResult(float(dtau.max()), float(dx.max()), samples, worst)


def replay(lib: JointsLibrary, ref: ChannelsReference, y: np.ndarray, r: np.ndarray) -> ReplayResult:
    """:func:`c_run` then :func:`compare`, in one process."""
    return compare(ref, c_run(lib, y.astype(lib.dtype).astype(float), r.astype(lib.dtype).astype(float)), y, r, lib.dtype)
