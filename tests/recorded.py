"""Recorded inputs for replay tests: (y_k, r_k) of a closed loop around the nominal chain.

The loop is the one of the generated example_main.c: x^(n) = ψ0·u + ξ(t), Euler with 10
substeps per sample and u held, r(t) = A·sin(2π·t) with its derivatives; ξ(t) is a
constant plus a sinusoid, so the observer has something to estimate. The controller
closing the loop is the compiled double build (tests/c_harness.py), so the recorded y is
the one a real loop would see, with tracking errors near zero where the finite-time
powers matter most.
"""

from __future__ import annotations

import math

import numpy as np
from c_harness import Controller


def reference(n: int, t: float, amplitude: float = 0.1) -> list[float]:
    """r, r', ..., r^(n) of A·sin(2π t)."""
    w = 2 * math.pi
    return [amplitude * w**i * math.sin(w * t + i * math.pi / 2) for i in range(n + 1)]


def nominal_loop(ctrl: Controller, psi0: float, ts: float, samples: int, amplitude: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Close the loop around the nominal chain for ``samples`` samples; return (y, r)."""
    n = ctrl.n
    x = [0.0] * n
    ys, rs = np.empty(samples), np.empty((samples, n + 1))
    state = ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(state, x[0])
    h = ts / 10
    for k in range(samples):
        t = k * ts
        r = reference(n, t, amplitude)
        ys[k], rs[k] = x[0], r
        u = float(ctrl.step(state, x[0], r))
        for sub in range(10):
            xi = 2.0 + 5.0 * math.sin(2 * math.pi * 0.5 * (t + sub * h))
            top = psi0 * u + xi
            for i in range(n - 1):
                x[i] += h * x[i + 1]
            x[n - 1] += h * top
    return ys, rs


def with_faults(y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Copies with a NaN y, an infinite r' and a NaN r^(n) planted at fixed samples."""
    y, r = y.copy(), r.copy()
    k = y.size
    y[k // 5] = math.nan
    r[k // 3, min(1, r.shape[1] - 1)] = math.inf
    r[k // 2, -1] = math.nan
    return y, r
