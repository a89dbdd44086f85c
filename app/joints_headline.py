"""The multi-joint report's headline: per experiment and joint, the design against its
comparison (the linear baseline with the same M0, variant ``linear`` of the study), in the
single-joint headline's columns and with its verdict rules (``rftc.headline``)."""

from __future__ import annotations

import math

import numpy as np

from rftc.document import Cell, Section
from rftc.headline import CHATTER_FACTOR, ROUGHNESS_FLOOR, RunFigures, _at_bound, _judge, _pair

DEG = 180 / math.pi
COMPARISON = "linear"  # the study's variant the headline compares with (one place)


def _figures(run, j: int, ts: float, window: tuple[float, float], amplitude_deg: float, bounds: tuple[float | None, float | None]) -> RunFigures:
    t = np.arange(run.q.shape[0]) * ts
    inside, before = (t >= window[0]) & (t <= window[1]), t < window[0]
    e, u = run.error[:, j] * DEG, run.tau[:, j]
    with np.errstate(invalid="ignore", over="ignore"):
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(u))):
            nan = math.nan
            return RunFigures(True, False, nan, nan, nan, nan, nan, _at_bound(np.nan_to_num(u), bounds))
        ew, uw = e[inside], u[inside]
        rms = float(np.sqrt(np.mean(uw**2)))
        peak = float(np.max(np.abs(ew)))
        return RunFigures(
            False,
            peak < amplitude_deg,
            peak,
            float(np.max(np.abs(e[before]))) if np.any(before) else math.nan,
            float(np.max(ew) - np.min(ew)),
            float(np.sqrt(np.mean(np.diff(uw) ** 2))) / rms if rms > 0 else math.nan,
            float(np.max(np.abs(uw))),
            _at_bound(u, bounds),
        )


def joints_headline(study, design) -> tuple[Section, list[dict[str, object]], list[str]]:
    """The headline section, its rows for results.json, and the CLI's warnings."""
    names = (design.name, design.baseline().name)
    ts = float(design.spec.ts)
    table, rows, warnings = [], [], []
    for exp, run in study.runs["design"].items():
        other = study.runs[COMPARISON][exp]
        for j in range(design.J):
            ctrl = design.joints[j].spec.controller
            bounds = (None if ctrl.u_min is None else float(ctrl.u_min), None if ctrl.u_max is None else float(ctrl.u_max))
            amplitude = float(design.spec.rig.joints[j].reference.amplitude)
            d = _figures(run, j, ts, study.window, amplitude, bounds)
            c = _figures(other, j, ts, study.window, amplitude, bounds)
            ratio = c.band_width / d.band_width if d.stable and c.stable and d.band_width > 0 else None
            findings, verdict, said = _judge(d, c, ratio, names, "°", "torque")
            css = "fail" if findings else "pass"
            table.append(
                [
                    exp,
                    str(j),
                    _pair(d.peak_error, c.peak_error),
                    _pair(d.band_width, c.band_width),
                    "–" if ratio is None else f"{ratio:.3g}",
                    _pair(d.roughness, c.roughness),
                    _pair(d.max_abs_u, c.max_abs_u),
                    Cell(verdict, css),
                ]
            )
            rows.append(
                {
                    "experiment": exp,
                    "joint": j,
                    "design": d.as_dict(),
                    "comparison": c.as_dict(),
                    "band_width_ratio_comparison_over_design": ratio,
                    "findings": list(findings),
                    "verdict": verdict,
                }
            )
            warnings += [f"{exp}, joint {j}: {w}" for w in said]
    sec = Section(f"Result: {names[0]} against its comparison {names[1]}", "result")
    sec.table(
        [
            "experiment",
            "joint",
            f"peak |error| {names[0]} / {names[1]} [deg]",
            "error band width [deg]",
            "band ratio (comparison / design)",
            "torque roughness rms(Δτ)/rms(τ)",
            "max |τ| [N·m]",
            "verdict",
        ],
        table,
    )
    lo, hi = study.window
    sec.para(
        f"Steady part t ∈ [{lo:g}, {hi:g}] s. Verdict rules as for a single joint: chatter is the design's roughness above {CHATTER_FACTOR:g}× its comparison's "
        f"and above {ROUGHNESS_FLOOR:g}, saturation the torque at controller.u_min/u_max, loss the comparison's band narrower or the design unbounded where the comparison is not."
    )
    return sec, rows, warnings
