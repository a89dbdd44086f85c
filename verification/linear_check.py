"""Linear cross-check of the baseline loop with python-control.

The GPIO/GPI baseline is linear, so its sampled-data loop on the manipulator,
linearised about an operating point, has closed-loop poles and margins that predict
which controller gain factors f (μ̂ = f·M0) keep it stable. The prediction stands
beside the nonlinear simulation's answer in the report.

Model (DESIGN.md §4), linearised about q = 0 at a moving operating point:
M·q̈ + (b + F_c·sech²(v/v_ε)/v_ε)·q̇ + K_g·q = τ, with v the operating speed. At the
reference's mean speed tanh(·) is saturated and the friction slope is ~0; at rest
(v = 0) it is F_c/v_ε, far larger than b. Both are available; the report uses the
moving one and says so.

Plant: ZOH-discretised (control.c2d). Controller: exactly as generated: u_k from x̂_k,
then x̂_{k+1} = x̂_k + Ts·(A_o x̂_k + B_o ψ̂0 u_k + L (y_k − x̂_0,k)) (Euler) with
ψ̂0 = 1/(f·M0) in the observer and M̂ = f·M0 in the law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import control as ct
import numpy as np

from rftc.designer.design import Design
from rftc.designer.rig import RigSpec
from rftc.verification.stability_interval import Interval, interval_around_one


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


def plant(rig: RigSpec, m0: Fraction, speed: float = math.inf) -> ct.StateSpace:
    """Continuous (q, q̇) model linearised about q = 0 at speed ``speed`` (inf: moving)."""
    mass = float(rig.inertia_ratio * m0)
    v_eps = float(rig.coulomb_velocity)
    slope = 0.0 if speed / v_eps > 350 else float(rig.coulomb) / v_eps / math.cosh(speed / v_eps) ** 2
    friction = float(rig.viscous) + slope
    stiffness = float(rig.gravity_gain(m0))
    a = np.array([[0.0, 1.0], [-stiffness / mass, -friction / mass]])
    return ct.ss(a, [[0.0], [1.0 / mass]], [[1.0, 0.0]], [[0.0]])


def controller(design: Design, f: float) -> ct.StateSpace:
    """The generated baseline as a discrete system from y to −u (negative feedback)."""
    if not design.is_linear or design.spec.codegen.scheme != "euler":
        raise ValueError("the linear cross-check models the linear baseline with Euler discretisation")
    n, N, ts = design.n, design.N, float(design.spec.ts)
    psi_hat = float(design.spec.psi0) / f  # ψ̂0 = 1/(f·M0)
    a_o = np.eye(N, k=1)
    b_o = np.zeros((N, 1))
    b_o[n - 1, 0] = psi_hat
    ell = np.array([[float(v)] for v in design.ell])
    gain = np.zeros((1, N))  # u = −K x̂ at r = 0: K = (c_1..c_n, 1 on ξ̂_0) / ψ̂0
    gain[0, :n] = [float(c) for c in design.c]
    gain[0, n] = 1.0
    gain /= psi_hat
    e1 = np.zeros((1, N))
    e1[0, 0] = 1.0
    phi = np.eye(N) + ts * (a_o - ell @ e1 - b_o @ gain)
    return ct.ss(phi, ts * ell, gain, [[0.0]], ts)


def margins(design: Design, rig: RigSpec, f: float, speed: float = math.inf) -> LoopMargins:
    """Closed-loop poles and classical margins of the sampled baseline loop at factor f."""
    m0 = 1 / design.spec.psi0
    pd = ct.c2d(plant(rig, m0, speed), float(design.spec.ts), "zoh")
    gc = controller(design, f)
    closed = ct.feedback(pd, gc)
    poles = tuple(complex(p) for p in closed.poles())
    loop = gc * pd
    gms, pm = _classical_margins(loop, float(design.spec.ts))
    return LoopMargins(max(abs(p) for p in poles), gms, pm, poles)


def _classical_margins(loop: ct.StateSpace, ts: float) -> tuple[tuple[float, ...], float | None]:
    """Gain margins and phase margin from a dense frequency response up to Nyquist, each
    crossing located by linear interpolation between its two grid points."""
    omega = np.geomspace(1e-2, math.pi / ts * 0.999, 20000)
    h = np.squeeze(loop.frequency_response(omega).complex)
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


def predicted_interval(design: Design, rig: RigSpec, speed: float = math.inf) -> Interval:
    """Interval of f around 1 where every closed-loop pole lies inside the unit circle."""
    return interval_around_one(lambda f: margins(design, rig, f, speed).spectral_radius < 1.0)
