"""The largest interval of a scale factor f around 1 over which a loop stays stable.

Used with f = the factor on the controller's nominal inertia (μ̂ = f·μ, experiment 3),
both for the linear prediction (python-control) and for the nonlinear simulation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Interval:
    """Stable for every probed f in (low, high); a bound is None when no loss was found."""

    low: float | None
    high: float | None
    probes: int

    def contains(self, f: float) -> bool:
        return (self.low is None or f > self.low) and (self.high is None or f < self.high)

    def describe(self) -> str:
        lo = "0" if self.low is None else f"{self.low:.4g}"
        hi = "inf" if self.high is None else f"{self.high:.4g}"
        return f"({lo}, {hi})"


def _edge(is_stable: Callable[[float], bool], inside: float, outside: float, rel_tol: float) -> tuple[float, int]:
    probes = 0
    while abs(outside - inside) > rel_tol * abs(inside):
        mid = (inside * outside) ** 0.5  # geometric: f is a ratio
        probes += 1
        if is_stable(mid):
            inside = mid
        else:
            outside = mid
    return outside, probes


def interval_around_one(
    is_stable: Callable[[float], bool],
    f_min: float = 1e-2,
    f_max: float = 1e2,
    grid: int = 12,
    rel_tol: float = 1e-3,
) -> Interval:
    """Walk a geometric grid out from f = 1 to the first unstable f each way, then bisect.

    Instability is assumed to persist past the first unstable grid point (true of a gain
    scaling that leaves a stable region once); the grid is fine enough that a narrow
    unstable pocket between grid points would be missed, which the probes count makes
    visible in a report.
    """
    if not is_stable(1.0):
        return Interval(1.0, 1.0, 1)
    probes = 1
    edges: list[float | None] = []
    for limit in (f_min, f_max):
        ratio = limit ** (1 / grid)
        inside, found = 1.0, None
        for step in range(1, grid + 1):
            f = ratio**step
            probes += 1
            if not is_stable(f):
                found = f
                break
            inside = f
        if found is None:
            edges.append(None)
            continue
        edge, extra = _edge(is_stable, inside, found, rel_tol)
        probes += extra
        edges.append(edge)
    return Interval(edges[0], edges[1], probes)
