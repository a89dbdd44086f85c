"""Metrics of one closed-loop run, as the report and results.json state them.

Angles in degrees, torque in N·m, over the steady-state window t ∈ [t0, t1] (the paper's
[2, 6] s). A run counts as stable when every sample is finite and the tracking error in
the window stays below the reference amplitude: a loop that cannot keep its error below
the signal it tracks has not been stabilised in any useful sense. "Stable" is therefore
"bounded over this run", not a proof. A run is *diverged* when a sample is not finite or
|q| exceeds DIVERGED_RAD; its numbers are then meaningless and reported as missing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

DEG = 180.0 / math.pi
DIVERGED_RAD = 1e3  # |q| beyond ~160 turns: no physical tracking run gets there


@dataclass(frozen=True)
class RunMetrics:
    stable: bool
    diverged: bool
    band_min_deg: float
    band_max_deg: float
    band_width_deg: float
    rms_error_deg: float
    max_abs_u: float
    roughness: float  # rms(Δu) / rms(u): how much of the torque is sample-to-sample jitter
    q_estimate_rms_deg: float  # rms(q̂ − q)
    xi_estimate_rms: float | None  # rms(ξ̂_0 − ξ), rad/s², when ξ is known
    xi_rms: float | None  # rms(ξ): the scale the estimation error compares with

    def as_dict(self) -> dict[str, float | bool | None]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def _rms(values: np.ndarray) -> float:
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run may overflow: inf is its answer
        return float(np.sqrt(np.mean(np.square(values)))) if values.size else math.nan


def run_metrics(traj, window: tuple[float, float], amplitude_rad: float, xi_true: np.ndarray | None = None) -> RunMetrics:
    """Metrics of ``traj`` (t, r, x, xhat, u, n) over ``window``."""
    inside = (traj.t >= window[0]) & (traj.t <= window[1])
    error = (traj.x[inside, 0] - traj.r[inside, 0]) * DEG
    u = traj.u[inside]
    finite = bool(np.all(np.isfinite(traj.x)) and np.all(np.isfinite(traj.u)) and np.all(np.isfinite(traj.xhat)))
    if not finite or float(np.max(np.abs(traj.x[:, 0]))) > DIVERGED_RAD:
        nan = math.nan
        return RunMetrics(False, True, nan, nan, nan, nan, nan, nan, nan, None, None)
    stable = error.size > 0 and float(np.max(np.abs(error))) < amplitude_rad * DEG
    xi_err = xi_rms = None
    if xi_true is not None:
        xi_err = _rms(traj.xhat[inside, traj.n] - xi_true[inside])
        xi_rms = _rms(xi_true[inside])
    u_rms = _rms(u)
    return RunMetrics(
        stable=stable,
        diverged=False,
        band_min_deg=float(np.min(error)),
        band_max_deg=float(np.max(error)),
        band_width_deg=float(np.max(error) - np.min(error)),
        rms_error_deg=_rms(error),
        max_abs_u=float(np.max(np.abs(u))),
        roughness=_rms(np.diff(u)) / u_rms if u_rms > 0 else math.nan,
        q_estimate_rms_deg=_rms((traj.xhat[inside, 0] - traj.x[inside, 0]) * DEG),
        xi_estimate_rms=xi_err,
        xi_rms=xi_rms,
    )
