"""Linear cross-check of the baseline loop with python-control.

The GPIO/GPI baseline is linear, so its sampled-data loop on the spec's rig, linearised
about an operating point, has closed-loop poles and margins that predict which
controller gain factors f (μ̂ = f·M0) keep it stable. The prediction stands beside the
nonlinear simulation's answer in the report.

Plant: CasADi's jacobian of the rig kind's own rhs and output (``plants.linearise``) at
the kind's operating point, ZOH-discretised (control.c2d). For the manipulator that
point is q = 0 while moving (q̇ → ∞): Coulomb friction is saturated there and its slope
zero (at rest it would be F_c/v_ε, far larger than b); the report says so.

Controller: CasADi's jacobian of the independent reference's law and observer update
(``verification/reference/law.py``) at x̂ = 0, r = 0, for the design rebuilt with ψ̂0 = ψ0/f
(``experiments.detuned``). The baseline's law and observer are linear, so the jacobian
is the controller itself, for either scheme: u_k = K x̂_k, x̂_{k+1} = Φ x̂_k + Γ_y y_k + Γ_u u_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import casadi as ca
import control as ct
import numpy as np

from rftc.designer.design import Design
from rftc.designer.spec.model import Spec
from rftc.verification.experiments import detuned, rig_plant
from rftc.verification.plants.kinds import plant_kind
from rftc.verification.plants.model import Plant, linearise
from rftc.verification.reference.law import ControllerStructure, ReferenceController, controller_functions, reference_scheme
from rftc.verification.studies.stability_interval import Interval, interval_around_one


@dataclass(frozen=True)
class LoopMargins:
    spectral_radius: float
    gain_margins: tuple[float, ...]  # 1/|L| at every −180° crossing, low frequency first
    phase_margin_deg: float | None  # at the first |L| = 1 crossing; None if there is none
    poles: tuple[complex, ...]

    @property
    def gain_interval(self) -> tuple[float | None, float | None]:
        """Gain factors (below 1, above 1) nearest to 1 at which the loop loses stability."""
        below = [g for g in self.gain_margins if g < 1]
        above = [g for g in self.gain_margins if g > 1]
        return (max(below) if below else None, min(above) if above else None)


def plant(p: Plant, x_op: np.ndarray) -> ct.StateSpace:
    """The continuous plant linearised about state ``x_op`` (u = 0, no load), by jacobian."""
    return ct.ss(*linearise(p, x_op))


def linear_plant(spec: Spec) -> ct.StateSpace:
    """The spec's rig linearised about its kind's operating point."""
    return plant(rig_plant(spec), plant_kind(spec).operating_point(spec))


@lru_cache(maxsize=16)
def _controller_jacobians(s: ControllerStructure) -> ca.Function:
    """(x̂, y, u, r, p) -> (∂u/∂x̂, ∂x̂⁺/∂x̂, ∂x̂⁺/∂y, ∂x̂⁺/∂u) of the reference's law and observer."""
    fns = controller_functions(s)
    xhat, y, u = ca.SX.sym("xhat", s.N), ca.SX.sym("y"), ca.SX.sym("u")
    r, p = ca.SX.sym("r", s.n + 1), ca.SX.sym("p", s.n_params)
    law, update = fns["law"](xhat, r, p), fns["observe"](xhat, y, u, p)
    outputs = [ca.jacobian(law, xhat), ca.jacobian(update, xhat), ca.jacobian(update, y), ca.jacobian(update, u)]
    return ca.Function("linear_controller", [xhat, y, u, r, p], outputs)


def controller(design: Design, f: float) -> ct.StateSpace:
    """The baseline as a discrete system from y to −u (negative feedback), built with ψ0/f.

    Predictor order (euler, rk4): the state is x̂_k, u_k = K x̂_k, so
    x̂_{k+1} = (Φ + Γ_u K) x̂_k + Γ_y y_k and −u_k = −K x̂_k (no feedthrough).
    Current order (implicit): the state is x̂_{k−1}; x̂_k = Φ x̂_{k−1} + Γ_y y_k + Γ_u u_{k−1}
    with u_{k−1} = K x̂_{k−1}, and u_k = K x̂_k, so A = Φ + Γ_u K, B = Γ_y, −u_k = −K A x̂_{k−1}
    − K Γ_y y_k (a feedthrough: u_k depends on y_k).

    The jacobians are taken at y = 1 (x̂ = 0, u = 0): the baseline is linear, so they are
    the same at every point, but backward Euler's innovation is solved in ln|z| (the
    reference's bisection), whose derivative is not defined at z = y − … = 0.
    """
    if not design.is_linear:
        raise ValueError("the linear cross-check models the linear baseline (ι = 0, ρ = 1) only")
    ref = ReferenceController.from_design(detuned(design, Fraction(f)))
    s = ref.structure
    current = reference_scheme(s).law_after_observe
    y_op = 1.0 if current else 0.0
    mats = _controller_jacobians(s)(np.zeros(s.N), y_op, 0.0, np.zeros(s.n + 1), np.asarray(ref.params))
    gain, phi, gamma_y, gamma_u = (np.asarray(m, dtype=float) for m in mats)
    a = phi + gamma_u @ gain
    if current:
        return ct.ss(a, gamma_y, -gain @ a, -gain @ gamma_y, float(design.spec.ts))
    return ct.ss(a, gamma_y, -gain, [[0.0]], float(design.spec.ts))


@lru_cache(maxsize=16)
def sampled_plant(spec: Spec) -> ct.StateSpace:
    """The linearised rig, ZOH-sampled at Ts: the same for every f, so computed once."""
    return ct.c2d(linear_plant(spec), float(spec.ts), "zoh")


def _loop(design: Design, f: float) -> tuple[ct.StateSpace, ct.StateSpace]:
    """(sampled plant, controller) of the baseline loop at factor f."""
    return sampled_plant(design.spec), controller(design, f)


def closed_loop_poles(design: Design, f: float) -> tuple[complex, ...]:
    pd, gc = _loop(design, f)
    return tuple(complex(p) for p in ct.feedback(pd, gc).poles())


def margins(design: Design, f: float) -> LoopMargins:
    """Closed-loop poles and classical margins of the sampled baseline loop at factor f."""
    pd, gc = _loop(design, f)
    poles = tuple(complex(p) for p in ct.feedback(pd, gc).poles())
    gms, pm = _classical_margins(gc * pd, float(design.spec.ts))
    return LoopMargins(max(abs(p) for p in poles), gms, pm, poles)


def frequency_response(sys: ct.StateSpace, omega: np.ndarray, ts: float) -> np.ndarray:
    """C (zI − A)⁻¹ B + D at z = exp(jωTs) of a SISO discrete system, all ω in one batched
    solve: python-control's ``frequency_response`` solves the same systems one ω at a time
    (bit for bit the same values, 3× slower)."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    z = np.exp(1j * omega * ts)
    x = np.linalg.solve(z[:, None, None] * np.eye(a.shape[0]) - a, np.broadcast_to(b, (z.size, *b.shape)))
    return (c @ x + d)[:, 0, 0]


def _classical_margins(loop: ct.StateSpace, ts: float) -> tuple[tuple[float, ...], float | None]:
    """Gain margins and phase margin from a dense frequency response up to Nyquist, each
    crossing located by linear interpolation between its two grid points."""
    omega = np.geomspace(1e-2, math.pi / ts * 0.999, 20000)
    h = frequency_response(loop, omega, ts)
    log_mag, phase = np.log(np.abs(h)), np.unwrap(np.angle(h))
    pm = None
    crossings = np.nonzero(np.diff(np.sign(log_mag)))[0]
    if crossings.size:
        i = crossings[0]
        s = log_mag[i] / (log_mag[i] - log_mag[i + 1])
        pm = float(np.degrees(phase[i] + s * (phase[i + 1] - phase[i])) % 360.0 - 180.0)
    margins = []
    odd = np.floor((phase - np.pi) / (2 * np.pi))  # which odd multiple of π lies below
    for i in np.nonzero(np.diff(odd))[0]:
        target = (2 * max(odd[i], odd[i + 1]) + 1) * np.pi
        s = (target - phase[i]) / (phase[i + 1] - phase[i])
        margins.append(float(np.exp(-(log_mag[i] + s * (log_mag[i + 1] - log_mag[i])))))
    return tuple(margins), pm


def predicted_interval(design: Design) -> Interval:
    """Interval of f around 1 where every closed-loop pole lies inside the unit circle."""
    return interval_around_one(lambda f: max(abs(p) for p in closed_loop_poles(design, f)) < 1.0)
