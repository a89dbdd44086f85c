"""The plant protocol every rig kind implements, and what is built on it once for all kinds.

A plant is split into a hashable *model* (its structure: orders, substeps, sensor kind)
and a numeric parameter vector, so the CasADi functions are built once per structure and
reused for any parameter values (:func:`plant_functions`). The parameter vector is the
model's own parameters followed by its sensor's.

The step function of a plant maps ``(x_k, u_k, t_k, load_k, p) -> x_{k+1}``: the input
``u_k`` and the load are held over the sample (zero-order hold) and the time-varying
disturbance is evaluated at the integrator's own stage times. Every kind's states are in
normal form for its controlled output y = h(x) = x[output_state]: the states from
``output_state`` on are y, ẏ, …, y^(n−1), so that the derivative of the last of them is
y^(n) (what the lumped disturbance is measured from). The output being a state makes it
free to read from any run, reference or C.

A *kind* (:class:`PlantKind`) adds to a model what the experiments, metrics, figures and
the report need: how to build the plant from a spec, its channels with their units and
display scales, the rules it puts on the spec, and its words.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import casadi as ca
import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.rigs.registry import Rig
from rftc.designer.spec.model import Spec
from rftc.verification.plants.sensors import SensorModel


class PlantModel:
    """The structure of a plant: named states and parameters, dynamics, output, sensor.

    Each kind's model is a frozen dataclass deriving from this (hashable: the CasADi
    functions are cached per structure) with a ``sensor`` field.
    """

    sensor: SensorModel
    output_state: int = 0  # index in x of the controlled output y
    #: inputs = outputs; > 1 (the arm) makes u, load and ν vectors of this length, the output
    #: h(x) = x[output_states] and each channel's states normal form from its output state on
    channels: int = 1

    @property
    def output_states(self) -> tuple[int, ...]:
        """Index in x of each channel's output (``(output_state,)`` for a single channel)."""
        return (self.output_state,)

    @property
    def state_names(self) -> tuple[str, ...]:
        raise NotImplementedError

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the model's own parameters (the sensor's follow them in p)."""
        raise NotImplementedError

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def n_params(self) -> int:
        """Length of p: the model's parameters, then its sensor's."""
        return len(self.param_names) + self.sensor.n_params

    def rhs(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        """ẋ = f(x, u, t, load; p), continuous time."""
        raise NotImplementedError

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        """x_{k+1} from x_k with u and load held over one sample."""
        raise NotImplementedError

    def output_expr(self, x: ca.SX, p: ca.SX) -> ca.SX:
        """The controlled output y = h(x) = x[output_states] in model units, before the sensor."""
        return ca.vertcat(*(x[i] for i in self.output_states))


@dataclass(frozen=True)
class Plant:
    """A plant model with its parameter values and initial state."""

    model: PlantModel
    params: tuple[float, ...]
    x0: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.params) != self.model.n_params or len(self.x0) != self.model.nx:
            raise ValueError(f"plant {self.model}: expected {self.model.n_params} params and {self.model.nx} states")

    def output(self, x: np.ndarray, nu: float = 0.0) -> float:
        """The sensor's measurement of one state with the sample's normal draw ``nu`` (no delay);
        a single-channel plant's (ValueError for more channels: :meth:`outputs`)."""
        self._one_channel("output")
        return float(plant_functions(self.model)[1](x, nu, np.asarray(self.params)))

    def true_output(self, x: np.ndarray) -> np.ndarray:
        """h(x) of every row of ``x`` (K, nx): the controlled output, before the sensor; a
        single-channel plant's (ValueError for more channels: :meth:`true_outputs`)."""
        self._one_channel("true_output")
        return x[:, self.model.output_state]

    def _one_channel(self, method: str) -> None:
        if self.model.channels != 1:
            raise ValueError(f"Plant.{method} reads one channel; this {type(self.model).__name__} has {self.model.channels} channels: use Plant.{method}s")

    def outputs(self, x: np.ndarray, nu: np.ndarray | float = 0.0) -> np.ndarray:
        """Every channel's measurement (``channels`` values) with the sample's draws ``nu``."""
        return np.asarray(plant_functions(self.model)[1](x, nu, np.asarray(self.params)), dtype=float).ravel()

    def true_outputs(self, x: np.ndarray) -> np.ndarray:
        """h(x) of every row of ``x`` (K, nx) for every channel: (K, channels)."""
        return x[:, list(self.model.output_states)]


def _channel_symbol(model: PlantModel, name: str) -> ca.SX:
    # a scalar symbol for one channel, exactly as before channels existed
    return ca.SX.sym(name) if model.channels == 1 else ca.SX.sym(name, model.channels)


def _symbols(model: PlantModel) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    x = ca.SX.sym("x", model.nx)
    u, t, load = _channel_symbol(model, "u"), ca.SX.sym("t"), _channel_symbol(model, "load")
    return x, u, t, load, ca.SX.sym("p", model.n_params)


@lru_cache(maxsize=32)
def plant_functions(model: PlantModel) -> tuple[ca.Function, ca.Function]:
    """(step, sensor) CasADi functions for one plant structure, built once.

    ``rftc_plant(x, u, t, load, p) -> x_next`` and ``rftc_sensor(x, nu, p) -> y`` (ν the
    sample's standard normal draw; the sensor's delay is the loops'); the names are fixed
    because the C-in-the-loop driver calls their generated C. With ``channels`` > 1, u,
    load, ν and y are vectors of that length.
    """
    x, u, t, load, p = _symbols(model)
    step = ca.Function("rftc_plant", [x, u, t, load, p], [model.step_expr(x, u, t, load, p)], ["x", "u", "t", "load", "p"], ["x_next"])
    nu = _channel_symbol(model, "nu")
    reading = model.sensor.measure(model.output_expr(x, p), nu, p[len(model.param_names) :])
    sensor = ca.Function("rftc_sensor", [x, nu, p], [reading], ["x", "nu", "p"], ["y"])
    return step, sensor


@lru_cache(maxsize=32)
def rhs_function(model: PlantModel) -> ca.Function:
    """``(x, u, t, load, p) -> ẋ``."""
    x, u, t, load, p = _symbols(model)
    return ca.Function("rftc_rhs", [x, u, t, load, p], [model.rhs(x, u, t, load, p)])


@lru_cache(maxsize=32)
def _jacobians(model: PlantModel) -> ca.Function:
    x, u, t, load, p = _symbols(model)
    f, h = model.rhs(x, u, t, load, p), model.output_expr(x, p)
    return ca.Function("rftc_linearised", [x, u, t, load, p], [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(h, x), ca.jacobian(h, u)])


def linearise(plant: Plant, x_op: np.ndarray, u_op: float = 0.0, t_op: float = 0.0) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of ẋ = f(x, u), y = h(x) about (x_op, u_op) at t_op, no load, by
    CasADi's jacobian of the model's own expressions."""
    mats = _jacobians(plant.model)(np.asarray(x_op, float), u_op, t_op, 0.0, np.asarray(plant.params))
    return tuple(np.asarray(m, dtype=float) for m in mats)


@dataclass(frozen=True)
class Channel:
    """One signal as reports show it: symbol, quantity, units and the display scale.

    ``scale`` turns model units into display units (180/π for an angle shown in degrees);
    ``inverse`` the other way (π/180: exactly what ``math.radians`` multiplies by).
    """

    symbol: str  # "q": the report writes q, q̂, q_r
    quantity: str  # "angle", "torque"
    unit: str  # display unit as written in brackets ("deg"), "" for none
    inline: str  # what follows a number in a sentence ("°", " N·m")
    model_unit: str  # "rad"
    scale: float = 1.0
    inverse: float = 1.0
    key_suffix: str = ""  # of results.json keys in display units ("_deg")

    def label(self, text: str) -> str:
        """``text [unit]``, or ``text`` alone for a plain unit."""
        return f"{text} [{self.unit}]" if self.unit else text


PLAIN_OUTPUT = Channel("x", "output", "", "", "")
PLAIN_INPUT = Channel("u", "input", "", "", "")


@dataclass(frozen=True)
class PlantKind:
    """A registry entry (``plant_kinds.PLANT_KINDS``): a plant model and how to use it.

    ``build(spec, substeps)`` is the plant with the spec's true parameters; ``check(spec)``
    raises a SpecError for a spec the kind cannot simulate; ``operating_point(spec)`` is
    the state about which ``linear_check`` linearises it.
    """

    key: str
    output: Channel
    input: Channel
    xi_unit: str  # unit of ξ = y^(n) − ψ0·u
    build: Callable[[Spec, int], Plant]
    check: Callable[[Spec], None]
    gain_experiment_amplitude: Callable[[Rig], Fraction]  # experiment 3's, display units
    operating_point: Callable[[Spec], np.ndarray]
    linearisation: str  # how the report describes that linearisation
    detuning: tuple[str, str]  # what the detuned controller uses, and what the plant keeps
    encoder_counts: str  # what an encoder's 2^bits counts span ("counts/rev")
    describe_rig: Callable[[Spec], str]  # the report's note on the rig
    load_words: tuple[str, str] = ("load", "")  # what experiment 2's load is called, and its inline unit

    def __reduce__(self) -> tuple[Callable[[str], PlantKind], tuple[str]]:
        # by its registry key: the entries hold lambdas, and a worker process has the registry too
        return (_registered_kind, (self.key,))


def _registered_kind(key: str) -> PlantKind:
    from rftc.verification.plants.kinds import PLANT_KINDS

    return PLANT_KINDS[key]


def check_nyquist(frequency: Fraction, ts: Fraction, field: str) -> None:
    """A sinusoid the loop samples lies below the Nyquist frequency, or a SpecError naming ``field``
    (a reference past it is no signal the sampled law can track, and 1e300 Hz overflows its derivatives)."""
    if 2 * frequency * ts >= 1:
        raise SpecError(field, "must be below the Nyquist frequency 1/(2*sampling.period)", f"{float(frequency):g}")
