"""An independent reference of the paper's n-link controller, eq. (20), in plain floats.

Written from the paper (with the errata of DESIGN.md §2), never from the templates or the
generated C. For joints j = 1..J with estimates ŝ^j = (q̂_0, …, q̂_{n−1}, ξ̂_0, …, ξ̂_{m−1}):

    τ = M0(q)·(q̈_r − Σ_{i<n} c_{i+1}·[q̂_i − q_r^(i)]^{ρ_{i+1}} − ξ̂_0)   (one row per joint)
    τ_j ← clip(τ_j, τ_min_j, τ_max_j)                                   (the applied torque)
    a   = M0(q)⁻¹·τ                                                     (numpy's LU solve)
    d/dt ŝ^j_k = ŝ^j_{k+1} + ℓ_k·[q_j − q̂^j_0]^{kι+1}  (+ a_j in equation k = n)

with [z]^a = sign(z)·|z|^a, q the measurement. Sample order: τ_k from ŝ_k, then ŝ_{k+1}
from y_k and τ_k held over Ts (forward Euler or classic RK4). M0 is the spec's constant
matrix, or the arm model's ``inertia(q, p, math)`` at the measured q. Non-finite inputs
hold the state and the last τ (fault 1); a non-finite τ does the same (fault 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rftc.designer.arm_model import inertia
from rftc.designer.design import Design
from rftc.designer.joints import JointsDesign


def sig(z: float, a: float) -> float:
    """sign(z)·|z|^a (Definition 1)."""
    return z if a == 1 else math.copysign(abs(z) ** a, z)


def nominal_inertia(design: JointsDesign) -> Callable[[np.ndarray], np.ndarray]:
    """q -> M0(q) as the controller sees it, in floats."""
    spec = design.spec
    if spec.inertia.kind == "model":
        assert spec.model is not None
        params = spec.model.map(float)
        return lambda q: np.array(inertia([float(v) for v in q], params, math), dtype=float)
    assert spec.inertia.matrix is not None
    constant = np.array([[float(v) for v in row] for row in spec.inertia.matrix])
    return lambda q: constant


@dataclass
class _Joint:
    n: int
    big_n: int
    c: list[float]
    rho: list[float]
    ell: list[float]
    powers: list[float]
    lo: float
    hi: float

    @classmethod
    def of(cls, d: Design) -> _Joint:
        ctrl = d.spec.controller
        return cls(
            d.n,
            d.N,
            [float(v) for v in d.c],
            [float(v) for v in d.rho],
            [float(v) for v in d.ell],
            [float(1 + k * d.spec.observer.iota) for k in range(1, d.N + 1)],
            -math.inf if ctrl.u_min is None else float(ctrl.u_min),
            math.inf if ctrl.u_max is None else float(ctrl.u_max),
        )

    def law(self, x: np.ndarray, r: np.ndarray) -> float:
        v = float(r[self.n]) - float(x[self.n])  # q_r^(n) − ξ̂_0
        for i in range(self.n):
            v -= self.c[i] * sig(float(x[i]) - float(r[i]), self.rho[i])
        return v

    def rhs(self, x: np.ndarray, y: float, a: float) -> np.ndarray:
        e = y - float(x[0])
        out = np.zeros(self.big_n)
        for k in range(1, self.big_n + 1):
            nxt = float(x[k]) if k < self.big_n else 0.0
            out[k - 1] = nxt + self.ell[k - 1] * sig(e, self.powers[k - 1]) + (a if k == self.n else 0.0)
        return out


@dataclass
class RefState:
    xhat: list[np.ndarray]
    u: np.ndarray
    fault: int = 0
    faults: int = 0

    def flat(self) -> np.ndarray:
        return np.concatenate(self.xhat)


class JointsReference:
    """Eq. (20) for a :class:`~rftc.designer.joints.JointsDesign`; ``m0`` overrides M0(q)."""

    def __init__(self, design: JointsDesign, m0: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.design = design
        self.joints = [_Joint.of(d) for d in design.joints]
        self.m0 = m0 or nominal_inertia(design)
        self.ts = float(design.spec.ts)
        self.scheme = design.joints[0].spec.codegen.scheme
        if self.scheme not in ("euler", "rk4"):
            raise ValueError(f"the multi-joint reference takes euler and rk4, not {self.scheme}")

    def initial(self, y0: np.ndarray) -> RefState:
        xs, fault = [], 0
        for jt, y in zip(self.joints, y0):
            x = np.zeros(jt.big_n)
            if math.isfinite(y):
                x[0] = y
            else:
                fault = 1
            xs.append(x)
        return RefState(xs, np.zeros(len(self.joints)), fault, fault)

    def state_from(self, flat: np.ndarray, u: np.ndarray) -> RefState:
        """A state with the given flat estimate (the C's layout: joint blocks in order)."""
        xs, at = [], 0
        for jt in self.joints:
            xs.append(np.array(flat[at : at + jt.big_n], dtype=float))
            at += jt.big_n
        return RefState(xs, np.array(u, dtype=float))

    def law(self, xhat: list[np.ndarray], y: np.ndarray, r: np.ndarray) -> np.ndarray:
        v = np.array([jt.law(x, r[j]) for j, (jt, x) in enumerate(zip(self.joints, xhat))])
        tau = self.m0(y) @ v
        return np.array([min(max(t, jt.lo), jt.hi) for t, jt in zip(tau, self.joints)])

    def observe(self, xhat: list[np.ndarray], y: np.ndarray, tau: np.ndarray) -> list[np.ndarray]:
        a = np.linalg.solve(self.m0(y), tau)
        out = []
        for j, (jt, x) in enumerate(zip(self.joints, xhat)):
            f = lambda z, jt=jt, j=j: jt.rhs(z, float(y[j]), float(a[j]))  # noqa: E731
            if self.scheme == "euler":
                out.append(x + self.ts * f(x))
            else:
                k1 = f(x)
                k2 = f(x + self.ts / 2 * k1)
                k3 = f(x + self.ts / 2 * k2)
                k4 = f(x + self.ts * k3)
                out.append(x + self.ts / 6 * (k1 + 2 * (k2 + k3) + k4))
        return out

    def step(self, s: RefState, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample; updates ``s`` in place and returns the applied τ."""
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(r))):
            s.fault, s.faults = 1, s.faults + 1
            return s.u.copy()
        tau = self.law(s.xhat, y, r)
        if not np.all(np.isfinite(tau)):
            s.fault, s.faults = 2, s.faults + 1
            return s.u.copy()
        s.xhat = self.observe(s.xhat, y, tau)
        s.u, s.fault = tau, 0
        return tau.copy()
