"""Plant models in CasADi SX: the chain of integrators and the single-link manipulator.

Every plant is split into a hashable *model* (its structure: orders, substeps, sensor
kind) and a numeric parameter vector, so the CasADi functions are built once per
structure and reused for any parameter values (see :func:`plant_functions`).

The step function of a plant maps ``(x_k, u_k, t_k, load_k, p) -> x_{k+1}``: the input
``u_k`` and the load are held over the sample (zero-order hold) and the time-varying
disturbance is evaluated at the integrator's own stage times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import casadi as ca
import numpy as np

from rftc.designer.rig import RigSpec


@dataclass(frozen=True)
class ChainModel:
    """x^(n) = ψ·u + ξ(t), ξ(t) = Σ_{i<d} a_i t^i, sampled *exactly*.

    With u held over the sample and ξ a polynomial, the chain's Taylor series over one
    step terminates, so the discretisation is exact (no integrator error): any residual
    observer error is the observer's own discretisation floor. Params: [Ts, ψ, a_0..a_{d−1}].
    """

    n: int
    degree: int  # d = number of coefficients of ξ (m for Assumption 1 to hold exactly)

    @property
    def nx(self) -> int:
        return self.n

    @property
    def n_params(self) -> int:
        return 2 + self.degree

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        h, psi = p[0], p[1]
        xi = [xi_derivative(p[2:], j, t) for j in range(self.degree)]
        rows = []
        for i in range(self.n):
            acc = 0
            for j in range(self.n - i):
                acc += x[i + j] * h**j / math.factorial(j)
            acc += (psi * u + load) * h ** (self.n - i) / math.factorial(self.n - i)
            for j, xi_j in enumerate(xi):
                k = self.n - i + j
                acc += xi_j * h**k / math.factorial(k)
            rows.append(acc)
        return ca.vertcat(*rows)

    def sensor_expr(self, x: ca.SX, p: ca.SX) -> ca.SX:
        return x[0]


def xi_derivative(coeffs: ca.SX | np.ndarray, j: int, t: ca.SX | np.ndarray) -> ca.SX | np.ndarray:
    """ξ^(j)(t) for ξ(t) = Σ_i a_i t^i (works on SX and on numpy arrays)."""
    out = 0 * t
    for i in range(j, coeffs.shape[0]):
        out = out + coeffs[i] * (math.factorial(i) // math.factorial(i - j)) * t ** (i - j)
    return out


@dataclass(frozen=True)
class ManipulatorModel:
    """DESIGN.md §4: M·q̈ + b·q̇ + K_g·sin q + F_c·tanh(q̇/v_ε) = τ + w(t) + load.

    State (q, q̇). Integrated by classic RK4 with ``substeps`` equal steps per sample;
    the model is smooth, so a fixed step suffices and no sign-power term is ever inside
    an integrator. ``w(t) = Σ A_i sin(2π f_i t + φ_i)``. The encoder (``encoder=True``)
    reports Δ·floor(q/Δ + 1/2), Δ = 2π/2^bits: the nearest count, ties toward +∞.
    Params: [Ts, M, b, K_g, F_c, v_ε, Δ, A_1, f_1, φ_1, …].
    """

    substeps: int
    n_sinusoids: int
    encoder: bool

    nx = 2

    @property
    def n_params(self) -> int:
        return 7 + 3 * self.n_sinusoids

    def rhs(self, x: ca.SX, tau: ca.SX, w: ca.SX, p: ca.SX) -> ca.SX:
        mass, b, kg, fc, veps = p[1], p[2], p[3], p[4], p[5]
        q, qd = x[0], x[1]
        return ca.vertcat(qd, (tau + w - b * qd - kg * ca.sin(q) - fc * ca.tanh(qd / veps)) / mass)

    def disturbance(self, t: ca.SX, p: ca.SX) -> ca.SX:
        w = 0
        for i in range(self.n_sinusoids):
            amp, freq, phase = p[7 + 3 * i], p[8 + 3 * i], p[9 + 3 * i]
            w += amp * ca.sin(2 * ca.pi * freq * t + phase)
        return w

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        h = p[0] / self.substeps
        tau = u + load
        w_start = self.disturbance(t, p)
        for i in range(self.substeps):
            t0 = t + i * h
            w_mid, w_end = self.disturbance(t0 + h / 2, p), self.disturbance(t0 + h, p)
            k1 = self.rhs(x, tau, w_start, p)
            k2 = self.rhs(x + h / 2 * k1, tau, w_mid, p)
            k3 = self.rhs(x + h / 2 * k2, tau, w_mid, p)
            k4 = self.rhs(x + h * k3, tau, w_end, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            w_start = w_end  # the end of one substep is the start of the next
        return x

    def sensor_expr(self, x: ca.SX, p: ca.SX) -> ca.SX:
        if not self.encoder:
            return x[0]
        quantum = p[6]
        return quantum * ca.floor(x[0] / quantum + 0.5)


PlantModel = ChainModel | ManipulatorModel


@dataclass(frozen=True)
class Plant:
    """A plant model with its parameter values and initial state."""

    model: PlantModel
    params: tuple[float, ...]
    x0: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.params) != self.model.n_params or len(self.x0) != self.model.nx:
            raise ValueError(f"plant {self.model}: expected {self.model.n_params} params and {self.model.nx} states")

    def output(self, x: np.ndarray) -> float:
        """The sensor reading y = h(x) for one state (used to initialise the observer)."""
        return float(plant_functions(self.model)[1](x, np.asarray(self.params)))


@lru_cache(maxsize=32)
def plant_functions(model: PlantModel) -> tuple[ca.Function, ca.Function]:
    """(step, sensor) CasADi functions for one plant structure, built once.

    ``rftc_plant(x, u, t, load, p) -> x_next`` and ``rftc_sensor(x, p) -> y``; the
    names are fixed because the C-in-the-loop driver calls their generated C.
    """
    x = ca.SX.sym("x", model.nx)
    u, t, load = ca.SX.sym("u"), ca.SX.sym("t"), ca.SX.sym("load")
    p = ca.SX.sym("p", model.n_params)
    step = ca.Function("rftc_plant", [x, u, t, load, p], [model.step_expr(x, u, t, load, p)], ["x", "u", "t", "load", "p"], ["x_next"])
    sensor = ca.Function("rftc_sensor", [x, p], [model.sensor_expr(x, p)], ["x", "p"], ["y"])
    return step, sensor


def chain_plant(n: int, ts: Fraction | float, psi: Fraction | float, coeffs: tuple[float, ...], x0: tuple[float, ...] | None = None) -> Plant:
    """The chain of integrators x^(n) = ψ·u + Σ a_i t^i, starting at ``x0`` (default 0)."""
    model = ChainModel(n, len(coeffs))
    return Plant(model, (float(ts), float(psi), *map(float, coeffs)), tuple(x0) if x0 else (0.0,) * n)


def manipulator_plant(rig: RigSpec, m0: Fraction, ts: Fraction, substeps: int = 4) -> Plant:
    """The manipulator of DESIGN.md §4 with every parameter taken from ``rig``.

    Args:
        rig: the spec's ``[rig]`` section.
        m0: the *true* nominal inertia M0 (1/ψ0 of the spec); kept separate from the
            controller's ψ0 so experiment 3 can detune the controller alone.
        ts: the sample period.
        substeps: RK4 steps per sample.
    """
    quantum = 2 * math.pi / 2**rig.encoder_bits if rig.encoder_bits else 0.0
    params = [
        float(ts),
        float(rig.inertia_ratio * m0),
        float(rig.viscous),
        float(rig.gravity_gain(m0)),
        float(rig.coulomb),
        float(rig.coulomb_velocity),
        quantum,
    ]
    for s in rig.disturbance:
        params += [float(s.amplitude), float(s.frequency), float(s.phase)]
    model = ManipulatorModel(substeps, len(rig.disturbance), rig.encoder_bits > 0)
    return Plant(model, tuple(params), (0.0, 0.0))
