"""Plant kind ``arm``: the planar J-link arm of DESIGN.md §4 in CasADi SX, J torques in, J angles out.

M, C·q̇ and G are ``designer/rigs/arm_model.py``'s expressions evaluated on SX (``ops=casadi``),
the same ones a controller's M0(q) is printed from; q̈ comes from that module's LDLᵀ
solve, so no inverse of M is ever formed. Checked against Pinocchio in
``tests/test_arm_pinocchio.py``.

The state is per joint in normal form, joint after joint: x = (q_0, q̇_0, q_1, q̇_1, …), so
joint j's output is x[2j] and its y^(2) the derivative of x[2j + 1]; u, the load and the
sensor's ν are J-vectors (``PlantModel.channels``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.rigs.arm import ArmRig
from rftc.designer.rigs.arm_model import ArmParams, Link, dynamics, inertia, solve_spd
from rftc.designer.spec.model import Spec
from rftc.verification.plants.manipulator import TORQUE
from rftc.verification.plants.model import Channel, Plant, PlantKind, PlantModel, check_nyquist, plant_functions
from rftc.verification.plants.sensors import SensorModel, sensor_model

#: per joint in p: link length, mass, centre of mass, inertia, armature, viscous, Coulomb, v_ε
JOINT_PARAMS = ("l", "m", "c", "I", "a", "b", "F_c", "v_eps")
_HEAD = ("Ts", "g_x", "g_y")


@dataclass(frozen=True)
class ArmModel(PlantModel):
    """M(q)q̈ + C(q, q̇)q̇ + G(q) + b∘q̇ + F_c∘tanh(q̇/v_ε) = τ + w(t), τ = u + load.

    Integrated by classic RK4 with ``substeps`` equal steps per sample (the model is
    smooth, as the single link's). ``w_j(t) = Σ A sin(2π f t + φ)`` over joint j's own
    sinusoids. Params: [Ts, g_x, g_y, then per joint l, m, c, I, a, b, F_c, v_ε, then per
    joint its sinusoids' A, f, φ], then the sensor's (every joint reads through it, an
    encoder with each joint's own zero offset).
    """

    joints: int
    substeps: int
    n_sinusoids: tuple[int, ...]  # per joint
    sensor: SensorModel

    @property
    def channels(self) -> int:  # type: ignore[override]
        return self.joints

    @property
    def output_states(self) -> tuple[int, ...]:
        return tuple(2 * j for j in range(self.joints))

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(name for j in range(self.joints) for name in (f"q{j}", f"qdot{j}"))

    @property
    def param_names(self) -> tuple[str, ...]:
        own = tuple(f"{k}_{j}" for j in range(self.joints) for k in JOINT_PARAMS)
        waves = tuple(f"{k}_{j}_{i + 1}" for j in range(self.joints) for i in range(self.n_sinusoids[j]) for k in ("A", "f", "phi"))
        return (*_HEAD, *own, *waves)

    def arm(self, p: ca.SX) -> ArmParams:
        """The arm whose numbers are the symbols of p (one compiled plant serves any values)."""
        base = len(_HEAD)
        links = tuple(Link(*(p[base + len(JOINT_PARAMS) * j + i] for i in range(5))) for j in range(self.joints))
        return ArmParams(links, (p[1], p[2]))

    def _friction(self, p: ca.SX, j: int) -> tuple[ca.SX, ca.SX, ca.SX]:
        at = len(_HEAD) + len(JOINT_PARAMS) * j + 5
        return p[at], p[at + 1], p[at + 2]

    def _waves(self, p: ca.SX) -> list[list[tuple[ca.SX, ca.SX, ca.SX]]]:
        """Per joint, its sinusoids' (A, ω, φ)."""
        at = len(_HEAD) + len(JOINT_PARAMS) * self.joints
        out = []
        for j in range(self.joints):
            out.append([(p[at + 3 * i], 2 * ca.pi * p[at + 3 * i + 1], p[at + 3 * i + 2]) for i in range(self.n_sinusoids[j])])
            at += 3 * self.n_sinusoids[j]
        return out

    def disturbance(self, t: ca.SX, p: ca.SX) -> list[ca.SX]:
        """w(t), one torque per joint."""
        return [sum((amp * ca.sin(omega * t + phase) for amp, omega, phase in waves), ca.SX(0)) for waves in self._waves(p)]

    def disturbance_series(self, t: ca.SX, dt: ca.SX, count: int, p: ca.SX) -> list[list[ca.SX]]:
        """w(t + i·dt) for i < count, each sinusoid rotated on by the addition formulas:
        four sin/cos per sinusoid whatever the count, in place of one per time."""
        series: list[list[ca.SX]] = [[ca.SX(0)] * self.joints for _ in range(count)]
        for j, waves in enumerate(self._waves(p)):
            for amp, omega, phase in waves:
                s, c = ca.sin(omega * t + phase), ca.cos(omega * t + phase)
                sd, cd = ca.sin(omega * dt), ca.cos(omega * dt)
                for i in range(count):
                    series[i][j] = series[i][j] + amp * s
                    s, c = s * cd + c * sd, c * cd - s * sd
        return series

    def _rhs(self, x: ca.SX, tau: list[ca.SX], w: list[ca.SX], p: ca.SX) -> ca.SX:
        arm = self.arm(p)
        q = [x[2 * j] for j in range(self.joints)]
        qd = [x[2 * j + 1] for j in range(self.joints)]
        m, c, g = dynamics(q, qd, arm, ca)
        rest = []
        for j in range(self.joints):
            b, fc, veps = self._friction(p, j)
            rest.append(tau[j] + w[j] - c[j] - g[j] - b * qd[j] - fc * ca.tanh(qd[j] / veps))
        qdd = solve_spd(m, rest)
        return ca.vertcat(*(v for j in range(self.joints) for v in (qd[j], qdd[j])))

    def _torque(self, u: ca.SX, load: ca.SX) -> list[ca.SX]:
        return [u[j] + load[j] for j in range(self.joints)]

    def rhs(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        return self._rhs(x, self._torque(u, load), self.disturbance(t, p), p)

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        h = p[0] / self.substeps
        tau = self._torque(u, load)
        w = self.disturbance_series(t, h / 2, 2 * self.substeps + 1, p)  # at every stage time t + i·h/2
        for i in range(self.substeps):
            w_start, w_mid, w_end = w[2 * i], w[2 * i + 1], w[2 * i + 2]
            k1 = self._rhs(x, tau, w_start, p)
            k2 = self._rhs(x + h / 2 * k1, tau, w_mid, p)
            k3 = self._rhs(x + h / 2 * k2, tau, w_mid, p)
            k4 = self._rhs(x + h * k3, tau, w_end, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # one evaluation of each repeated term (a stage's sin/cos, the parameters' products)
        return ca.cse(x)


def arm_values(arm: ArmParams) -> tuple[float, ...]:
    """g_x, g_y and the links' five numbers each, as floats, in ``ArmModel``'s order (no friction)."""
    out = [float(arm.gravity[0]), float(arm.gravity[1])]
    for k in arm.links:
        out += [float(k.length), float(k.mass), float(k.com), float(k.inertia), float(k.armature)]
    return tuple(out)


def arm_plant(rig: ArmRig, ts: Fraction | float, substeps: int = 4, x0: tuple[float, ...] | None = None, offsets: tuple[float, ...] | None = None) -> Plant:
    """The rig's true arm (:meth:`ArmRig.true_arm`) with its friction, disturbances and sensor.

    Parameters
    ----------
    rig : the spec's ``[rig]`` of kind arm
    ts : the sample period [s]
    substeps : RK4 steps per sample
    x0 : the initial state, interleaved (q_0, q̇_0, …); at rest at q = 0 by default
    offsets : per joint, its encoder's zero offset in counts (an encoder sensor only);
        the sensor's own offset on every joint by default
    """
    true = rig.true_arm()
    params = [float(ts), float(true.gravity[0]), float(true.gravity[1])]
    for k, joint in zip(true.links, rig.joints):
        params += [float(k.length), float(k.mass), float(k.com), float(k.inertia), float(k.armature)]
        params += [float(joint.viscous), float(joint.coulomb), float(joint.coulomb_velocity)]
    for joint in rig.joints:
        for s in joint.disturbance:
            params += [float(s.amplitude), float(s.frequency), float(s.phase)]
    sensor, sensor_params = sensor_model(rig.sensor, rig.encoder_span, rig.channels, offsets)
    model = ArmModel(rig.channels, substeps, tuple(len(j.disturbance) for j in rig.joints), sensor)
    return Plant(model, (*params, *sensor_params), x0 if x0 is not None else (0.0,) * (2 * rig.channels))


def open_loop(plant: Plant, t: np.ndarray, u: np.ndarray, load: np.ndarray | None = None) -> np.ndarray:
    """States x_0..x_K of ``plant`` from its x0 under held torques u_k (K, channels) at t_k (K,).

    One CasADi ``mapaccum`` of the plant's own step over the K samples (no Python loop per
    sample): what a test or an open-loop study runs; a closed loop composes
    ``plants.plant_functions(model)[0]`` with its controller instead.
    """
    model = plant.model
    u = np.asarray(u, dtype=float).reshape(len(t), model.channels)
    load = np.zeros_like(u) if load is None else np.asarray(load, dtype=float).reshape(u.shape)
    step = plant_functions(model)[0].mapaccum("rftc_open_loop", len(t))
    params = np.tile(np.asarray(plant.params)[:, None], (1, len(t)))
    states = np.asarray(step(np.asarray(plant.x0), u.T, np.asarray(t, dtype=float)[None, :], load.T, params))
    return np.vstack([np.asarray(plant.x0)[None, :], states.T])


@dataclass(frozen=True)
class ArmFunctions:
    """Numeric CasADi functions of one arm structure (J joints), parameters as an input.

    ``inertia(q, a) -> M``, ``bias(q, qd, a) -> C(q, q̇)q̇ + G(q)``, ``forward(q, qd, tau, a) -> q̈``
    with ``a`` = :func:`arm_values` of the arm (no friction, no disturbance): what a
    reference controller evaluates M0(q) with, and what the Pinocchio test compares.
    """

    inertia: ca.Function
    bias: ca.Function
    forward: ca.Function


def arm_functions(joints: int) -> ArmFunctions:
    """:class:`ArmFunctions` for ``joints`` joints, from ``designer/rigs/arm_model.py`` on SX."""
    q, qd, tau = ca.SX.sym("q", joints), ca.SX.sym("qd", joints), ca.SX.sym("tau", joints)
    a = ca.SX.sym("a", 2 + 5 * joints)
    arm = ArmParams(tuple(Link(*(a[2 + 5 * j + i] for i in range(5))) for j in range(joints)), (a[0], a[1]))
    ql, qdl = [q[j] for j in range(joints)], [qd[j] for j in range(joints)]
    m, cqd, g = dynamics(ql, qdl, arm, ca)
    bias = [c + gj for c, gj in zip(cqd, g)]
    qdd = solve_spd(m, [tau[j] - bias[j] for j in range(joints)])
    return ArmFunctions(
        ca.Function("arm_inertia", [q, a], [ca.vertcat(*[ca.horzcat(*row) for row in m])]),
        ca.Function("arm_bias", [q, qd, a], [ca.vertcat(*bias)]),
        ca.Function("arm_forward", [q, qd, tau, a], [ca.vertcat(*qdd)]),
    )


def _rig(spec: Spec) -> ArmRig:
    assert isinstance(spec.rig, ArmRig)
    return spec.rig


def _check(spec: Spec) -> None:
    if spec.n != 2:
        raise SpecError("plant.order", "must be 2 for the arm rig (each joint: q'' = M0(q)^-1 tau + xi)", spec.n)
    for j, joint in enumerate(_rig(spec).joints):
        check_nyquist(joint.reference.frequency, spec.ts, f"rig.joints[{j}].reference.frequency")
        for i, s in enumerate(joint.disturbance):
            if 2 * s.frequency * spec.ts >= 1:
                raise SpecError(
                    f"rig.joints[{j}].disturbance[{i}].frequency", "must be below the Nyquist frequency 1/(2*sampling.period)", str(float(s.frequency))
                )


def _describe(spec: Spec) -> str:
    rig = _rig(spec)
    nominal = rig.nominal().map(float)
    m0 = np.array(inertia([0.0] * rig.channels, nominal, math))
    links = "; ".join(f"link {j}: {k.length:g} m, {k.mass:g} kg" for j, k in enumerate(nominal.links))
    g = tuple(float(v) for v in rig.gravity)
    return (
        f"The rig is an interpretation (DESIGN.md §4), with the parameters of this spec's [rig]: a planar {rig.channels}-link arm "
        f"({links}), gravity ({g[0]:g}, {g[1]:g}) m/s² in its plane, joint-side torques; at q = 0 its nominal inertia matrix has "
        f"diagonal {', '.join(f'{v:.3g}' for v in np.diag(m0))} kg·m², the true arm {float(rig.inertia_ratio):g} times the nominal one, "
        "viscous and smoothed Coulomb friction and sinusoidal disturbance torques per joint. The numbers speak for that model, not for any hardware."
    )


ARM = PlantKind(
    key="arm",
    output=Channel("q", "angle", "deg", "°", "rad", scale=180.0 / math.pi, inverse=math.pi / 180.0, key_suffix="_deg"),
    input=TORQUE,
    xi_unit="rad/s²",
    build=lambda spec, substeps: arm_plant(_rig(spec), spec.ts, substeps),
    check=_check,
    gain_experiment_amplitude=lambda rig: rig.reference.amplitude,
    # at rest: q̇ → ∞ as for the single link would make the Coriolis terms' slope 0·∞
    operating_point=lambda spec: np.zeros(2 * _rig(spec).channels),
    linearisation="arm linearised about q = 0 at rest, Coulomb friction's slope at rest included",
    detuning=("f·M0(q)", "M(q)"),
    encoder_counts="counts/rev",
    describe_rig=_describe,
    load_words=("load", TORQUE.inline),
)
