"""Metrics of one closed-loop run, as the report and results.json state them.

The output's metrics are in the display unit of the plant kind's output channel (degrees
for the manipulator's angle, plain units for the chain), the input's in its model unit,
over the steady-state window t ∈ [t0, t1] (the paper's [2, 6] s). A run counts as stable
when every sample is finite and the tracking error in the window stays below the
reference amplitude: a loop that cannot keep its error below the signal it tracks has not
been stabilised in any useful sense. "Stable" is therefore "bounded over this run", not a
proof. A run is *diverged* when a sample is not finite or |h(x)| exceeds DIVERGED (model
units); its numbers are then meaningless and reported as missing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from rftc.verification.plants.model import Channel

DIVERGED = 1e3  # |h(x)|: ~160 turns of the manipulator, 2000 amplitudes of the chain's default reference


@dataclass(frozen=True)
class RunMetrics:
    """Output metrics in the channel's display unit; results.json keys add its suffix."""

    stable: bool
    diverged: bool
    band_min: float
    band_max: float
    band_width: float
    rms_error: float
    max_abs_u: float
    roughness: float  # rms(Δu) / rms(u): how much of the input is sample-to-sample jitter
    estimate_rms: float  # rms(x̂_0 − h(x))
    xi_estimate_rms: float | None  # rms(ξ̂_0 − ξ), model units, when ξ is known
    xi_rms: float | None  # rms(ξ): the scale the estimation error compares with

    def as_dict(self, channel: Channel) -> dict[str, float | bool | None]:
        """The metrics under results.json's keys (``band_min_deg``, ``q_estimate_rms_deg`` for an angle)."""
        out = {}
        for key, value in asdict(self).items():
            name = f"{channel.symbol}_{key}" if key == "estimate_rms" else key
            if key in _DISPLAY:
                name += channel.key_suffix
            out[name] = None if isinstance(value, float) and not math.isfinite(value) else value
        return out


_DISPLAY = frozenset(("band_min", "band_max", "band_width", "rms_error", "estimate_rms"))


def _rms(values: np.ndarray) -> float:
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run may overflow: inf is its answer
        return float(np.sqrt(np.mean(np.square(values)))) if values.size else math.nan


def _inside(traj, window: tuple[float, float]) -> np.ndarray:
    return (traj.t >= window[0]) & (traj.t <= window[1])


def _window_error(traj, inside: np.ndarray, channel: Channel) -> np.ndarray:
    return (traj.output[inside] - traj.r[inside, 0]) * channel.scale


def _diverged(traj) -> bool:
    finite = bool(np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u)) and np.all(np.isfinite(traj.xhat)))
    return not finite or float(np.max(np.abs(traj.output))) > DIVERGED


def _bounded(error: np.ndarray, amplitude: float, channel: Channel) -> bool:
    return float(np.max(np.abs(error))) < amplitude * channel.scale


def shows_instability(block, window: tuple[float, float], amplitude: float, channel: Channel) -> bool:
    """Whether a stretch of a run already makes the whole run not stable in run_metrics' sense:
    it diverges, or its error leaves the amplitude inside the window (the same expressions
    as run_metrics, so a run stopped here gets the same verdict as the whole run)."""
    if block.t.size == 0:
        return False
    if _diverged(block):
        return True
    error = _window_error(block, _inside(block, window), channel)
    return error.size > 0 and not _bounded(error, amplitude, channel)


def run_metrics(traj, window: tuple[float, float], amplitude: float, channel: Channel, xi_true: np.ndarray | None = None) -> RunMetrics:
    """Metrics of ``traj`` (t, r, output, x, xhat, u, n) over ``window``; ``amplitude`` in model units."""
    inside = _inside(traj, window)
    error = _window_error(traj, inside, channel)
    u = traj.u[inside]
    if _diverged(traj):
        nan = math.nan
        return RunMetrics(False, True, nan, nan, nan, nan, nan, nan, nan, None, None)
    stable = error.size > 0 and _bounded(error, amplitude, channel)
    xi_err = xi_rms = None
    if xi_true is not None:
        xi_err = _rms(traj.xhat[inside, traj.n] - xi_true[inside])
        xi_rms = _rms(xi_true[inside])
    u_rms = _rms(u)
    return RunMetrics(
        stable=stable,
        diverged=False,
        band_min=float(np.min(error)),
        band_max=float(np.max(error)),
        band_width=float(np.max(error) - np.min(error)),
        rms_error=_rms(error),
        max_abs_u=float(np.max(np.abs(u))),
        roughness=_rms(np.diff(u)) / u_rms if u_rms > 0 else math.nan,
        estimate_rms=_rms((traj.xhat[inside, 0] - traj.output[inside]) * channel.scale),
        xi_estimate_rms=xi_err,
        xi_rms=xi_rms,
    )
