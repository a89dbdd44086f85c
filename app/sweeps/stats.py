"""Statistics of a sweep's rows per design point: median, quartiles and range over realisations.

A quantised loop is chaotic (a 1e-16 change moves a count edge and two runs part ways),
so one run is one sample, never a measurement: every number a sweep or a tune reports is
a statistic over realisations. Quartiles are numpy's linear-interpolation percentiles
over the runs that did not diverge; ``stable`` is the fraction of all runs that stayed
bounded (metrics.py's definition).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

#: The metrics summarised per point, in report order.
STAT_METRICS = ("peak_error", "roughness", "band_width", "rms_error", "max_abs_u")


def spread(values: Sequence[float]) -> dict[str, float | None]:
    """median, q1, q3, min, max of the finite ``values`` (None when there are none)."""
    finite = np.asarray([v for v in values if isinstance(v, (int, float)) and math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return dict.fromkeys(("median", "q1", "q3", "min", "max"))
    q1, med, q3 = np.percentile(finite, [25, 50, 75])
    return {"median": float(med), "q1": float(q1), "q3": float(q3), "min": float(finite.min()), "max": float(finite.max())}


def point_stats(rows: Sequence[dict[str, object]], metrics: Sequence[str] = STAT_METRICS) -> dict[str, Any]:
    """The statistics of one point's rows, of ``metrics`` (the rows' keys)."""
    ran = [r for r in rows if r["certified"]]
    bounded = [r for r in ran if not r["diverged"]]
    out: dict[str, Any] = {
        "runs": len(rows),
        "certified": bool(ran) and len(ran) == len(rows),
        "stable_fraction": (sum(bool(r["stable"]) for r in ran) / len(ran)) if ran else 0.0,
        "diverged": sum(bool(r["diverged"]) for r in ran),
    }
    for metric in metrics:
        out[metric] = spread([r[metric] for r in bounded])  # type: ignore[misc]
    return out


def by_point(rows: Iterable[dict[str, object]]) -> dict[int, list[dict[str, object]]]:
    """Rows grouped by point index, each group ordered by realisation."""
    groups: dict[int, list[dict[str, object]]] = defaultdict(list)
    for row in rows:
        groups[int(row["point"])].append(row)  # type: ignore[call-overload]
    return {k: sorted(v, key=lambda r: int(r["realisation"])) for k, v in sorted(groups.items())}  # type: ignore[call-overload]
