"""Plant kind ``chain``: x^(n) = ψ·u + ξ(t) in CasADi SX, sampled exactly.

ξ(t) = Σ_{i<d} a_i t^i + Σ_j A_j sin(2π f_j t + φ_j). With u held over the sample the
chain's Taylor series over one step terminates for the polynomial part, so that part is
exact (no integrator error): any residual observer error is the observer's own
discretisation floor. The sinusoids' series does not terminate; it is summed until its
terms fall below 2^-60 of the first (``sin_terms``, fixed per structure from ω·Ts ≤ π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.rigs.chain import ChainRig
from rftc.designer.rigs.fields import Sinusoid
from rftc.designer.spec.model import Spec
from rftc.verification.plants.model import PLAIN_INPUT, PLAIN_OUTPUT, Plant, PlantKind, PlantModel
from rftc.verification.plants.sensors import IdealModel, SensorModel, sensor_model

_SERIES_TOLERANCE = 2.0**-60


@dataclass(frozen=True)
class ChainModel(PlantModel):
    """The chain of n integrators with a polynomial-plus-sinusoids ξ(t).

    Params: [Ts, ψ, a_0..a_{d−1}, A_1, f_1, φ_1, …], then the sensor's.
    """

    n: int
    degree: int  # d = number of coefficients of ξ (m for Assumption 1 to hold exactly)
    n_sinusoids: int = 0
    sin_terms: int = 0  # Taylor terms of each sinusoid per step
    sensor: SensorModel = IdealModel()

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(f"x{i}" for i in range(self.n))

    @property
    def param_names(self) -> tuple[str, ...]:
        waves = tuple(f"{k}_{i + 1}" for i in range(self.n_sinusoids) for k in ("A", "f", "phi"))
        return ("Ts", "psi", *(f"a_{i}" for i in range(self.degree)), *waves)

    def _waves(self, p: ca.SX) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
        base = 2 + self.degree
        return [(p[base + 3 * i], 2 * ca.pi * p[base + 3 * i + 1], p[base + 3 * i + 2]) for i in range(self.n_sinusoids)]

    def xi(self, t: ca.SX, p: ca.SX) -> ca.SX:
        """ξ(t), polynomial plus sinusoids."""
        out = xi_derivative(p[2 : 2 + self.degree], 0, t)
        for amp, omega, phase in self._waves(p):
            out = out + amp * ca.sin(omega * t + phase)
        return out

    def rhs(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        return ca.vertcat(*(x[i + 1] for i in range(self.n - 1)), p[1] * u + load + self.xi(t, p))

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        h, psi = p[0], p[1]
        xi = [xi_derivative(p[2 : 2 + self.degree], j, t) for j in range(self.degree)]
        waves = []
        for amp, omega, phase in self._waves(p):
            s, c = ca.sin(omega * t + phase), ca.cos(omega * t + phase)
            cycle = (s, c, -s, -c)  # sin(θ + jπ/2), exactly
            waves.append([amp * omega**j * cycle[j % 4] for j in range(self.sin_terms)])
        rows = []
        for i in range(self.n):
            acc = 0
            for j in range(self.n - i):
                acc += x[i + j] * h**j / math.factorial(j)
            acc += (psi * u + load) * h ** (self.n - i) / math.factorial(self.n - i)
            for j, xi_j in enumerate(xi):
                k = self.n - i + j
                acc += xi_j * h**k / math.factorial(k)
            for derivatives in waves:
                for j, g_j in enumerate(derivatives):
                    k = self.n - i + j
                    acc += g_j * h**k / math.factorial(k)
            rows.append(acc)
        return ca.vertcat(*rows)


def xi_derivative(coeffs: ca.SX | np.ndarray, j: int, t: ca.SX | np.ndarray) -> ca.SX | np.ndarray:
    """ξ^(j)(t) for ξ(t) = Σ_i a_i t^i (works on SX and on numpy arrays)."""
    out = 0 * t
    for i in range(j, coeffs.shape[0]):
        out = out + coeffs[i] * (math.factorial(i) // math.factorial(i - j)) * t ** (i - j)
    return out


def series_terms(omega_h: float) -> int:
    """Taylor terms J of a sinusoid over one step: the first J with (ωh)^J/J! < 2^-60."""
    if omega_h <= 0:
        return 1
    terms, term = 1, omega_h
    while term >= _SERIES_TOLERANCE:
        terms += 1
        term *= omega_h / terms
    return terms


def chain_plant(
    n: int,
    ts: Fraction | float,
    psi: Fraction | float,
    coeffs: tuple[float, ...],
    x0: tuple[float, ...] | None = None,
    sinusoids: tuple[Sinusoid, ...] = (),
    sensor: tuple[SensorModel, tuple[float, ...]] = (IdealModel(), ()),
) -> Plant:
    """The chain x^(n) = ψ·u + Σ a_i t^i + Σ A_j sin(2π f_j t + φ_j), from ``x0`` (default 0)."""
    waves: list[float] = []
    for s in sinusoids:
        waves += [float(s.amplitude), float(s.frequency), float(s.phase)]
    omega_h = max((2 * math.pi * float(s.frequency) * float(ts) for s in sinusoids), default=0.0)
    terms = series_terms(omega_h) if sinusoids else 0
    model = ChainModel(n, len(coeffs), len(sinusoids), terms, sensor[0])
    params = (float(ts), float(psi), *map(float, coeffs), *waves, *sensor[1])
    return Plant(model, params, tuple(x0) if x0 else (0.0,) * n)


def _rig(spec: Spec) -> ChainRig:
    assert isinstance(spec.rig, ChainRig)
    return spec.rig


def _build(spec: Spec, _substeps: int) -> Plant:
    rig = _rig(spec)
    psi_true = spec.psi0 * rig.input_gain_ratio
    return chain_plant(spec.n, spec.ts, psi_true, tuple(map(float, rig.polynomial)), None, rig.disturbance, sensor_model(rig.sensor, rig.encoder_span))


def _check(spec: Spec) -> None:
    for i, s in enumerate(_rig(spec).disturbance):
        if 2 * s.frequency * spec.ts >= 1:
            raise SpecError(f"rig.disturbance.sinusoids[{i}].frequency", "must be below the Nyquist frequency 1/(2*sampling.period)", str(float(s.frequency)))


def _describe(spec: Spec) -> str:
    rig = _rig(spec)
    step = "" if rig.load is None else f", and experiment 2's step of {float(rig.load.value):g} in ξ on [{float(rig.load.start):g}, {float(rig.load.stop):g}) s"
    return (
        f"The plant is the chain x^({spec.n}) = ψ_true·u + ξ(t) with ψ_true = {float(rig.input_gain_ratio):g}·ψ0, ξ a polynomial with "
        f"{len(rig.polynomial)} coefficient(s) (the observer models degree {spec.m - 1}) plus {len(rig.disturbance)} sinusoid(s){step}. "
        "With ψ_true ≠ ψ0, ξ also holds (ψ_true − ψ0)·u, which no polynomial is: the experiments test robustness, "
        "the finite-time section the claim where the model is exact."
    )


CHAIN = PlantKind(
    key="chain",
    output=PLAIN_OUTPUT,
    input=PLAIN_INPUT,
    xi_unit="",
    build=_build,
    check=_check,
    gain_experiment_amplitude=lambda rig: rig.reference.amplitude,
    operating_point=lambda spec: np.zeros(spec.n),
    linearisation="the chain is linear, so its linearisation is exact",
    detuning=("ψ0/f", "its own input gain"),
    encoder_counts="counts per unit of output",
    describe_rig=_describe,
    load_words=("step in ξ", ""),
)
