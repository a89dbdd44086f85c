"""How far reference runs part when they differ only by what a C's numbers cannot resolve.

The C and the CasADi reference evaluate the same equations in a different order and a C
resolves no finer than one ulp of its scalar, so they differ by round-off in every
sample. A loop that damps such differences keeps them at round-off level and the fixed
tolerances of ``checks.py`` hold (the paper's design on the manipulator: ~2e-8 rad
against 1e-6). The finite-time observer is not Lipschitz at zero error: its powers
k·ι + 1 < 1 make the sampled map expanding near e = 0, so in some designs a difference
of one ulp grows until it reaches the size of the observer's own chatter (the chain with
n = 3, m = 2, ι = −2/11, Ts = 1e-3: 1e-16 in x_0 becomes 4e-6 by t = 1 s and 4e-3 by
t = 2 s). No C, however correct, can then agree with the reference better than the
reference agrees with itself; and a float C, whose e = y − x̂_0 is resolved to ~6e-8 of
y, departs from the double reference much further than a double one.

So the yardstick is measured: the reference is run again with its measurement y rounded
to the grid of one ulp of the C's scalar at the run's largest |y| (``resolution``),
shifted by each of OFFSETS: len(OFFSETS) runs that differ from the reference and from
each other by what the C cannot resolve. The same for the free-running replay on the
recorded y. The *spread* is the largest deviation between any two of these runs and the
reference, measured as the check measures the C. A check passes when the C's deviation
is within its fixed tolerance or within SAFETY × the spread. The error band is bounded
through the output: two runs' bands can differ by at most their largest output
difference inside the window, so the band's spread is that difference relative to the
band (a band, the extreme of a chattering signal, can jump between runs that happen to
agree elsewhere).

SAFETY comes from ``bench/roundoff_spread.py``: over the verify test matrix (n, m ∈ 1..4
and 2 + 8; double and float; Ts = 1e-3 and 2e-3; 1 s), the generated C deviated by at
most 0.73× the spread, and 16 further rounded reference runs per design by at most 9.3×
(a design whose chatter bursts now and then: n = 3, m = 2, Ts = 1e-3, double); 20
leaves a margin of 2.

A planted fault is not hidden by this: every fault the tests plant changes one sample's
arithmetic by far more than round-off and fails the one-sample replay, which is never
widened; and the spread is computed only when a fixed tolerance is exceeded, so a loop
that damps round-off is held to the fixed tolerances alone.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from rftc.designer.design import Design
from rftc.verification.plants.model import Plant, PlantModel
from rftc.verification.plants.sensors import EncoderModel, IdealModel, SensorModel
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.loop import Signals, Trajectory, simulate

#: bits of the significand of the C's scalar type: the resolution of its numbers
SIGNIFICAND_BITS = {"double": 53, "float": 24}
SAFETY = 20.0
#: the perturbed reference runs: the measurement rounded to the grid of the C's resolution
#: shifted by these fractions of one step (a C resolves no finer than its own numbers)
OFFSETS = tuple(k / 8 for k in range(8))


def resolution(scalar: str, magnitude: float) -> float:
    """The spacing of the C scalar's numbers at ``magnitude``: one ulp of it."""
    if magnitude <= 0 or not np.isfinite(magnitude):
        return np.finfo(float).tiny
    return 2.0 ** (math.floor(math.log2(magnitude)) + 1 - SIGNIFICAND_BITS[scalar])


def rounded(y: np.ndarray, quantum: float, offset: float) -> np.ndarray:
    """y rounded to the grid {quantum·(k − offset)}: the encoder's model on recorded samples."""
    return quantum * (np.floor(y / quantum + offset + 0.5) - offset)


def with_rounded_sensor(plant: Plant, quantum: float, offset: float) -> Plant:
    """The plant with its (ideal) sensor replaced by an encoder of ``quantum`` whose zero is
    ``offset`` counts off: y rounded to the grid {quantum·(k − offset)}."""
    own = len(plant.model.param_names)
    model = dataclasses.replace(plant.model, sensor=EncoderModel())  # type: ignore[type-var]
    return Plant(model, (*plant.params[:own], quantum, offset), plant.x0)


@dataclass(frozen=True)
class PlaybackModel(PlantModel):
    """A "plant" that plays back a recorded output: x_{k+1} = load_k, y_k = x_k.

    With load_k = y_{k+1} the reference closed loop is the reference controller fed the
    recorded y_k: the free-running replay, in the reference's own arithmetic.
    """

    sensor: SensorModel = IdealModel()

    @property
    def state_names(self) -> tuple[str, ...]:
        return ("y",)

    @property
    def param_names(self) -> tuple[str, ...]:
        return ()

    def rhs(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        return 0 * x

    def step_expr(self, x: ca.SX, u: ca.SX, t: ca.SX, load: ca.SX, p: ca.SX) -> ca.SX:
        return load


def playback(controller: ReferenceController, y: np.ndarray, t: np.ndarray, r: np.ndarray) -> Trajectory:
    """The reference controller run free on the recorded y_k, r_k (x̂ from its init)."""
    following = np.append(y[1:], y[-1])
    return simulate(controller, Plant(PlaybackModel(), (), (float(y[0]),)), Signals(t, r, following))


def max_rel(a: np.ndarray, b: np.ndarray, scale: np.ndarray | float) -> np.ndarray:
    """max_k |a − b| / scale, per column; inf where either side is not finite."""
    d = np.abs(np.asarray(a, float) - np.asarray(b, float))
    d = np.where(np.isfinite(d), d, np.inf)
    scale = np.where(np.asarray(scale) > 0, scale, np.finfo(float).tiny)
    return d.max(axis=0) / scale


def free_deviation(ref: Trajectory, xhat: np.ndarray, u: np.ndarray, base: Trajectory | None = None) -> np.ndarray:
    """x̂_0..x̂_{N−1}, then u: the largest deviation from ``base`` (default ``ref``) relative
    to the largest value of that signal in ``ref``."""
    other = ref if base is None else base
    x = max_rel(xhat, other.xhat, np.abs(ref.xhat).max(axis=0))
    return np.append(x, float(max_rel(u, other.u, float(np.abs(ref.u).max()))))


def band_deviation(ref: tuple[float, float], got: tuple[float, float]) -> float:
    """How far an error band [min, max] is from the reference's, relative to the reference's size."""
    size = band_size(ref)
    dev = max(abs(got[0] - ref[0]), abs(got[1] - ref[1])) / size if size > 0 else float("inf")
    return dev if np.isfinite(dev) else float("inf")


def band_size(band: tuple[float, float]) -> float:
    return max(abs(band[0]), abs(band[1]))


def _largest_pairwise(runs: list[Trajectory], measure: Callable[[Trajectory, Trajectory], float]) -> float:
    return max(measure(a, b) for i, a in enumerate(runs) for b in runs[i + 1 :])


@dataclass
class Spread:
    """The reference's disagreement with itself; each part is computed on first use.

    ``ref`` is the reference closed loop of ``design`` on ``plant`` (ideal sensor) over
    ``signals``; ``window`` the error band's; ``band`` the reference's band in the
    display unit and ``scale`` the display scale, so that the band's spread is relative
    to it; ``scalar`` the C's, which sets the resolution of the perturbed runs.
    """

    design: Design
    plant: Plant
    signals: Signals
    ref: Trajectory
    window: tuple[float, float]
    band: tuple[float, float]
    scale: float
    scalar: str

    @cached_property
    def quantum(self) -> float:
        """One ulp of the C's scalar at the largest |y| of the run."""
        return resolution(self.scalar, float(np.max(np.abs(self.ref.y))))

    @cached_property
    def _controller(self) -> ReferenceController:
        return ReferenceController.from_design(self.design)

    @cached_property
    def _loops(self) -> list[Trajectory]:
        plants = (with_rounded_sensor(self.plant, self.quantum, f) for f in OFFSETS)
        return [self.ref, *(simulate(self._controller, p, self.signals) for p in plants)]

    @cached_property
    def closed_loop(self) -> float:
        """Largest max_k |y_a − y_b| between two of the closed-loop runs (model units)."""
        return _largest_pairwise(self._loops, lambda a, b: float(max_rel(a.output, b.output, 1.0)))

    @cached_property
    def error_band(self) -> float:
        """Largest output difference inside the band window between two runs, relative to
        the reference's band: what the band may move by between them."""
        inside = (self.ref.t >= self.window[0]) & (self.ref.t <= self.window[1])
        size = band_size(self.band) / self.scale
        dev = _largest_pairwise(self._loops, lambda a, b: float(max_rel(a.output[inside], b.output[inside], 1.0)))
        return dev / size if size > 0 else float("inf")

    @cached_property
    def free(self) -> float:
        """Largest free-running deviation (the worst of x̂ and u) between two reference replays."""
        ref = self.ref
        runs = [playback(self._controller, y, ref.t, ref.r) for y in (ref.y, *(rounded(ref.y, self.quantum, f) for f in OFFSETS))]
        return _largest_pairwise(runs, lambda a, b: float(free_deviation(ref, b.xhat, b.u, a).max()))
