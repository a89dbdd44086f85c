"""Observer convergence on the chain of integrators, where Assumption 1 holds exactly.

The plant is x^(n) = ψ0·u + ξ(t) with ξ a polynomial of degree m−1, sampled exactly
(``ChainModel``), so the continuous-time observer would converge to zero error; what
remains is the observer's own discretisation floor. A run reports, per component
(x̂_i − x^(i), ξ̂_j − ξ^(j)), the estimation error relative to max|truth| of that
component, its floor (the largest such error over the last ``FLOOR_WINDOW`` s) and one
settling time: the first sample after which no component again exceeds
``SETTLE_FACTOR`` × its own floor.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from rftc.designer.design import Design, derive
from rftc.designer.spec.model import Spec, parse_spec
from rftc.verification.experiments import sinusoid_reference
from rftc.verification.plants.chain import chain_plant, xi_derivative
from rftc.verification.plants.model import Plant
from rftc.verification.reference.compiled import LoopKey
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.loop import Signals, Trajectory, simulate

FLOOR_WINDOW = 1.0  # s: one full period of the 1 Hz reference
SETTLE_FACTOR = 2.0
XI_COEFFS = (1.0, -0.8, 0.3)  # ξ(t) = 1 − 0.8 t + 0.3 t², truncated to degree m−1
XI_RATIO = -0.25  # a_i = a_{i−1}·XI_RATIO for i ≥ 3, so that ξ has degree exactly m−1 for any m
X0 = (0.2, -0.5, 0.4)  # initial x, ẋ, ẍ (then 0): the observer starts wrong in all but x̂_0


def xi_coefficients(m: int) -> tuple[float, ...]:
    """a_0..a_{m−1} of ξ: XI_COEFFS, continued geometrically past degree 2."""
    coeffs = list(XI_COEFFS[:m])
    while len(coeffs) < m:
        coeffs.append(coeffs[-1] * XI_RATIO)
    return tuple(coeffs)


def initial_state(n: int) -> tuple[float, ...]:
    """x(0) = X0, padded with zeros (or cut) to n states."""
    return (*X0[:n], *(0.0,) * max(0, n - len(X0)))


def chain_spec(n: int, m: int, ts: Fraction, linear: bool = False, observer_bandwidth: int = 40) -> Spec:
    """A chain design with every pole at −10 (law) and −``observer_bandwidth`` (observer)."""
    big_n = n + m
    doc = {
        "name": "chain",
        "plant": {"order": n, "input_gain": 1},
        "disturbance": {"order": m},
        "controller": {"rho": "1" if linear else "9/10", "poles": {"bandwidth": 10}},
        "observer": {"iota": "0" if linear else f"-2/{2 * big_n + 1}", "poles": {"bandwidth": observer_bandwidth}},
        "sampling": {"period": str(ts)},
    }
    return parse_spec(doc)


@dataclass(frozen=True)
class ObserverRun:
    """Normalised estimation error of one chain run and what it says."""

    t: np.ndarray
    error: np.ndarray  # (K, N): |estimate − truth| / max|truth| of that component
    floor: np.ndarray  # (N,) worst normalised error over the last FLOOR_WINDOW s
    settle_time: float
    scale: np.ndarray  # (N,) max |truth| of each component, the normaliser
    trajectory: Trajectory
    coefficients: np.ndarray  # a_0..a_{m−1} of ξ


def true_extended_state(traj: Trajectory, coeffs: np.ndarray, m: int) -> np.ndarray:
    """(K, N): x, ẋ, …, x^(n−1) from the plant, then ξ, ξ', …, ξ^(m−1) analytically."""
    xi = [xi_derivative(coeffs, j, traj.t) for j in range(m)]
    return np.column_stack([traj.x, *xi])


def floors(t: np.ndarray, error: np.ndarray, window: float = FLOOR_WINDOW) -> np.ndarray:
    """(N,) the largest error of each component over the last ``window`` seconds."""
    return error[t >= t[-1] - window].max(axis=0)


def time_below(t: np.ndarray, error: np.ndarray, level: np.ndarray) -> float:
    """First t_k after which every component j stays ≤ level_j (inf if it never does)."""
    above = np.nonzero((error > level).any(axis=1))[0]
    if not above.size:
        return float(t[0])
    return float(t[above[-1] + 1]) if above[-1] + 1 < t.size else float("inf")


def _plant(design: Design, psi_factor: float = 1.0) -> Plant:
    coeffs = tuple(np.array(xi_coefficients(design.m)))
    return chain_plant(design.n, design.spec.ts, float(design.spec.psi0) * psi_factor, coeffs, initial_state(design.n))


def reference_key(design: Design) -> LoopKey:
    """What the compiled reference loop of :func:`chain_run` depends on (``reference_c``)."""
    return _plant(design).model, ReferenceController.from_design(design).structure


def chain_run(design: Design, duration: float = 4.0, amplitude: float = 0.5, frequency: float = 1.0, psi_factor: float = 1.0) -> ObserverRun:
    """Closed loop of ``design`` on the exact chain, tracking A·sin(2πft).

    ``psi_factor`` ≠ 1 makes the plant's input gain differ from ψ0, which breaks
    Assumption 1 (ξ then contains Δψ·u); used to show the floor test can fail.
    """
    spec = design.spec
    coeffs = np.array(xi_coefficients(design.m))
    plant = _plant(design, psi_factor)
    samples = int(round(duration / float(spec.ts)))
    t = np.arange(samples) * float(spec.ts)
    signals = Signals(t, sinusoid_reference(design.n, amplitude, frequency, t), np.zeros(samples))
    traj = simulate(ReferenceController.from_design(design), plant, signals)
    truth = true_extended_state(traj, coeffs, design.m)
    abs_err = np.abs(traj.xhat - truth)
    abs_err = np.where(np.isfinite(abs_err), abs_err, np.inf)
    scale = np.abs(truth).max(axis=0)
    error = abs_err / np.where(scale > 0, scale, 1.0)
    floor = floors(t, error)
    return ObserverRun(t, error, floor, time_below(t, error, SETTLE_FACTOR * floor), scale, traj, coeffs)


def common_settling(a: ObserverRun, b: ObserverRun) -> tuple[float, float]:
    """Times for ``a`` and ``b`` to settle to the same level: SETTLE_FACTOR × the larger floor."""
    level = SETTLE_FACTOR * np.maximum(a.floor, b.floor)
    return time_below(a.t, a.error, level), time_below(b.t, b.error, level)


def finite_time_and_linear(n: int, m: int, ts: Fraction, **kw: float) -> tuple[ObserverRun, ObserverRun]:
    """The finite-time design and its linear baseline (same poles) on the same run."""
    design = derive(chain_spec(n, m, ts))
    linear = derive(dataclasses.replace(design.spec.linear_baseline(), name="chain_gpic"))
    return chain_run(design, **kw), chain_run(linear, **kw)
