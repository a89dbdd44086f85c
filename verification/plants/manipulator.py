"""Plant kind ``manipulator``: the single-link manipulator of DESIGN.md §4 in CasADi SX."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.rigs.manipulator import ManipulatorRig
from rftc.designer.spec.model import Spec
from rftc.verification.paper_facts import EXP3_AMPLITUDE_DEG
from rftc.verification.plants.model import Channel, Plant, PlantKind, PlantModel
from rftc.verification.plants.sensors import SensorModel, sensor_model

TORQUE = Channel("u", "torque", "N m", " N·m", "N m")


@dataclass(frozen=True)
class ManipulatorModel(PlantModel):
    """DESIGN.md §4: M·q̈ + b·q̇ + K_g·sin q + F_c·tanh(q̇/v_ε) = τ + w(t), τ = u + load.

    State (q, q̇), output q. Integrated by classic RK4 with ``substeps`` equal steps per
    sample; the model is smooth, so a fixed step suffices and no sign-power term is ever
    inside an integrator. ``w(t) = Σ A_i sin(2π f_i t + φ_i)``.
    Params: [Ts, M, b, K_g, F_c, v_ε, A_1, f_1, φ_1, …], then the sensor's.
    """

    substeps: int
    n_sinusoids: int
    sensor: SensorModel

    @property
    def state_names(self) -> tuple[str, ...]:
        return ("q", "qdot")

    @property
    def param_names(self) -> tuple[str, ...]:
        waves = tuple(f"{k}_{i + 1}" for i in range(self.n_sinusoids) for k in ("A", "f", "phi"))
        return ("Ts", "M", "b", "K_g", "F_c", "v_eps", *waves)

    def _rhs(self, x: ca.SX, tau: ca.SX, w: ca.SX, p: ca.SX) -> ca.SX:
        mass, b, kg, fc, veps = p[1], p[2], p[3], p[4], p[5]
        q, qd = x[0], x[1]
        return ca.vertcat(qd, (tau + w - b * qd - kg * ca.sin(q) - fc * ca.tanh(qd / veps)) / mass)

    def disturbance(self, t: ca.SX, p: ca.SX) -> ca.SX:
        w = 0
        for i in range(self.n_sinusoids):
            amp, freq, phase = p[6 + 3 * i], p[7 + 3 * i], p[8 + 3 * i]
            w += amp * ca.sin(2 * ca.pi * freq * t + phase)
        return w

    def rhs(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        return self._rhs(x, u + load, self.disturbance(t, p), p)

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        h = p[0] / self.substeps
        tau = u + load
        w_start = self.disturbance(t, p)
        for i in range(self.substeps):
            t0 = t + i * h
            w_mid, w_end = self.disturbance(t0 + h / 2, p), self.disturbance(t0 + h, p)
            k1 = self._rhs(x, tau, w_start, p)
            k2 = self._rhs(x + h / 2 * k1, tau, w_mid, p)
            k3 = self._rhs(x + h / 2 * k2, tau, w_mid, p)
            k4 = self._rhs(x + h * k3, tau, w_end, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            w_start = w_end  # the end of one substep is the start of the next
        return x


def manipulator_plant(rig: ManipulatorRig, m0: Fraction, ts: Fraction, substeps: int = 4) -> Plant:
    """The manipulator of DESIGN.md §4 with every parameter taken from ``rig``.

    Args:
        rig: the spec's ``[rig]`` section.
        m0: the *true* nominal inertia M0 (1/ψ0 of the spec); kept separate from the
            controller's ψ0 so experiment 3 can detune the controller alone.
        ts: the sample period.
        substeps: RK4 steps per sample.
    """
    sensor, sensor_params = sensor_model(rig.sensor, rig.encoder_span)
    params = [
        float(ts),
        float(rig.inertia_ratio * m0),
        float(rig.viscous),
        float(rig.gravity_gain(m0)),
        float(rig.coulomb),
        float(rig.coulomb_velocity),
    ]
    for s in rig.disturbance:
        params += [float(s.amplitude), float(s.frequency), float(s.phase)]
    model = ManipulatorModel(substeps, len(rig.disturbance), sensor)
    return Plant(model, (*params, *sensor_params), (0.0, 0.0))


def _rig(spec: Spec) -> ManipulatorRig:
    assert isinstance(spec.rig, ManipulatorRig)
    return spec.rig


def _check(spec: Spec) -> None:
    if spec.n != 2:
        raise SpecError("plant.order", "must be 2 for the manipulator rig (q'' = psi0*tau + xi)", spec.n)


def _describe(spec: Spec) -> str:
    rig, m0 = _rig(spec), 1 / spec.psi0
    return (
        f"The rig is an interpretation (DESIGN.md §4), with the parameters of this spec's [rig]: a {float(rig.link_mass):g} kg, "
        f"{float(rig.link_length):g} m link (J = {float(rig.link_inertia()):.3g} kg·m²) seen through a reduction of {float(rig.reduction(m0)):.4g} so that "
        f"its inertia at the motor is M0 = {float(m0):.4g}, a true inertia of {float(rig.inertia_ratio):g}·M0, viscous and smoothed Coulomb "
        f"friction, and {len(rig.disturbance)} sinusoidal disturbance torque(s). The numbers speak for that model, not for any hardware."
    )


MANIPULATOR = PlantKind(
    key="manipulator",
    output=Channel("q", "angle", "deg", "°", "rad", scale=180.0 / math.pi, inverse=math.pi / 180.0, key_suffix="_deg"),
    input=TORQUE,
    xi_unit="rad/s²",
    build=lambda spec, substeps: manipulator_plant(_rig(spec), 1 / spec.psi0, spec.ts, substeps),
    check=_check,
    gain_experiment_amplitude=lambda _rig: EXP3_AMPLITUDE_DEG,
    # q̇ → ∞: Coulomb friction saturated, its slope tanh' = 0 (at rest it would be F_c/v_ε, far above b)
    operating_point=lambda _spec: np.array([0.0, math.inf]),
    linearisation="plant linearised about q = 0 while moving, Coulomb friction's slope taken as zero",
    detuning=("f·M0", "M0"),
    encoder_counts="counts/rev",
    describe_rig=_describe,
    load_words=("load", TORQUE.inline),
)
