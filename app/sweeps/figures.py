"""Figures of a sweep: each metric vs a swept variable (median and quartiles over runs), and
for a two-dimensional grid a stability map.

Every statistic is over the runs sharing the plotted value (all realisations, and all
values of the axes not drawn): a line is a median, the shaded band the interquartile range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rftc.designer.errors import SpecError
from rftc.designer.numbers import parse_number
from rftc.output.figures import _png, fixed_margins, plt
from rftc.sweeps.plan import Axis
from rftc.sweeps.stats import spread

# on two lines: on one, the first label was longer than its panel is high
PANELS = (("peak_error", "peak |e| over the band window\n(output unit: deg for an angle)"), ("roughness", "roughness rms(Δu)/rms(u)"))
_MAX_LINES = 6
#: inches, for two-line labels beside 8-character ticks or log minor ticks ("6×10⁻³")
_MARGINS = {"left": 1.2, "right": 0.15, "top": 0.5, "bottom": 0.6, "wgap": 1.2}


def _numeric(values: Sequence[object]) -> list[float] | None:
    try:
        return [float(parse_number(v, "value")) for v in values]
    except SpecError:
        return None


def _label(value: object) -> str:
    return str(value)


def _rows_at(rows: Sequence[dict[str, object]], overrides: dict[int, dict[str, object]], want: dict[str, object]) -> list[dict[str, object]]:
    return [r for r in rows if all(overrides[int(r["point"])].get(k) == v for k, v in want.items())]  # type: ignore[call-overload]


def metric_figure(axis: Axis, others: Sequence[Axis], rows: Sequence[dict[str, object]], overrides: dict[int, dict[str, object]]) -> bytes:
    """Each metric of PANELS vs ``axis``: median and quartiles, one line per value of a small second axis."""
    key = axis.keys[0]
    xs = _numeric(axis.values)
    positions = xs if xs is not None else list(range(len(axis.values)))
    series: list[tuple[str, dict[str, object]]] = [("all runs", {})]
    if len(others) == 1 and len(others[0].values) <= _MAX_LINES:
        other = others[0]
        series = [(f"{other.name} = {_label(v)}", {other.keys[0]: v}) for v in other.values]
    fig, panels = plt.subplots(1, len(PANELS), figsize=(5.2 * len(PANELS), 3.8), squeeze=False)
    for ax, (metric, ylabel) in zip(panels[0], PANELS):
        positive = True
        for label, fixed in series:
            stats = [spread([r[metric] for r in _rows_at(rows, overrides, {**fixed, key: v}) if not r["diverged"] and r["certified"]]) for v in axis.values]  # type: ignore[misc]
            med = np.array([math.nan if s["median"] is None else s["median"] for s in stats])
            q1 = np.array([math.nan if s["q1"] is None else s["q1"] for s in stats])
            q3 = np.array([math.nan if s["q3"] is None else s["q3"] for s in stats])
            positive = positive and bool(np.all(med[np.isfinite(med)] > 0))
            (line,) = ax.plot(positions, med, "o-", lw=1.2, ms=3, label=label)
            ax.fill_between(positions, q1, q3, color=line.get_color(), alpha=0.2, lw=0)
        if positive:
            ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.set_xlabel(axis.name)
        if xs is None:
            ax.set_xticks(positions, [_label(v) for v in axis.values])
        elif min(xs) > 0 and max(xs) / min(xs) > 30:
            ax.set_xscale("log")
        elif all(x == int(x) for x in xs) and len(xs) <= 12:
            ax.set_xticks(xs, [_label(v) for v in axis.values])
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fixed_margins(fig, title=f"sweep over {axis.name}: median (line) and quartiles (band) over runs", **_MARGINS)
    return _png(fig)


def stability_map(x_axis: Axis, y_axis: Axis, rows: Sequence[dict[str, object]], overrides: dict[int, dict[str, object]]) -> bytes:
    """Fraction of runs that stayed bounded at each grid cell, the median peak error written in it."""
    fx, fy = x_axis.keys[0], y_axis.keys[0]
    frac = np.full((len(y_axis.values), len(x_axis.values)), np.nan)
    fig, ax = plt.subplots(figsize=(max(6.0, 2.5 + 0.8 * len(x_axis.values)), max(3.5, 1.6 + 0.5 * len(y_axis.values))))
    for j, yv in enumerate(y_axis.values):
        for i, xv in enumerate(x_axis.values):
            cell = [r for r in _rows_at(rows, overrides, {fx: xv, fy: yv}) if r["certified"]]
            if not cell:
                continue
            frac[j, i] = sum(bool(r["stable"]) for r in cell) / len(cell)
            med = spread([r["peak_error"] for r in cell if not r["diverged"]])["median"]  # type: ignore[misc]
            if len(x_axis.values) * len(y_axis.values) <= 150:
                ax.text(i, j, "–" if med is None else f"{med:.2g}°", ha="center", va="center", fontsize=7)
    image = ax.imshow(frac, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(x_axis.values)), [_label(v) for v in x_axis.values], rotation=45, fontsize=7)
    ax.set_yticks(range(len(y_axis.values)), [_label(v) for v in y_axis.values], fontsize=7)
    ax.set_xlabel(x_axis.name)
    ax.set_ylabel(y_axis.name)
    fig.colorbar(image, ax=ax, label="fraction of runs stable")
    ax.set_title("stability map (blank: not certified);\nin each cell the median peak |e|", fontsize=9)
    fig.tight_layout()
    return _png(fig)


def scatter_figure(axis: Axis, rows: Sequence[dict[str, object]], overrides: dict[int, dict[str, object]]) -> bytes:
    """Each metric of PANELS vs a randomly drawn variable, one dot per run."""
    key = axis.keys[0]
    fig, panels = plt.subplots(1, len(PANELS), figsize=(5.2 * len(PANELS), 3.8), squeeze=False)
    ran = [r for r in rows if r["certified"] and not r["diverged"]]
    xs = [float(parse_number(overrides[int(r["point"])][key], key)) for r in ran]  # type: ignore[call-overload]
    for ax, (metric, ylabel) in zip(panels[0], PANELS):
        ax.plot(xs, [r[metric] for r in ran], ".", ms=3, alpha=0.6)
        ax.set_xlabel(axis.name)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    fixed_margins(fig, title=f"sweep over {axis.name} (random draws): one dot per run", **_MARGINS)
    return _png(fig)


def sweep_figures(axes: Sequence[Axis], rows: Sequence[dict[str, object]], overrides: dict[int, dict[str, object]]) -> dict[str, bytes]:
    """{path: PNG} for the sweep's axes: figures/sweep_<axis>.png, figures/stability_map.png."""
    grid = [a for a in axes if not a.random and len(a.values) >= 2]
    files = {}
    for axis in grid:
        files[f"figures/sweep_{axis.keys[0]}.png"] = metric_figure(axis, [a for a in grid if a is not axis], rows, overrides)
    for axis in (a for a in axes if a.random):
        files[f"figures/sweep_{axis.keys[0]}.png"] = scatter_figure(axis, rows, overrides)
    if len(grid) == 2:
        files["figures/stability_map.png"] = stability_map(grid[0], grid[1], rows, overrides)
    return files
