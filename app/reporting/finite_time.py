"""The report's section on the paper's finite-time claim (``verification/studies/finite_time.py``):
the settling table, the floors at Ts and Ts/2, a log-scale figure, and sentences that
follow the measured numbers."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

from rftc.output.figures import _png as png
from rftc.output.figures import fixed_margins
from rftc.reporting.document import Section, verdict
from rftc.verification.studies.chain import SETTLE_FACTOR, initial_state
from rftc.verification.studies.finite_time import DURATION, FLOOR_WINDOW, Estimate, FiniteTimeStudy, finite_time_study

if TYPE_CHECKING:
    from rftc.designer.design import Design

FIGURE = "figures/finite_time.png"
#: relative floors below this are round-off, not discretisation: their factors are not judged
ROUND_OFF = 1e-12
#: the GPIO's higher estimates of an n = 1 chain sit at round-off of 1e-13..1e-11 (they are
#: integrated differences): below this its floors are left out of its factors
LINEAR_ROUND_OFF = 1e-10
#: a floor is the maximum of a chattering error over a finite window, so the measured factor
#: is allowed this far outside [2, 2^(−r_k/ι)] (where it lies outside at all: by up to 5 % over
#: n, m ∈ 1..3, Ts = 1e-4 … 1e-3, bench/observer_settling.py, but for the last estimates of
#: some n = 1 designs, which the report then names)
SLACK = 0.8
_BUCKETS = 600  # points per curve of the figure


def _s(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:.3g}"


def _e(value: float) -> str:
    return "–" if not math.isfinite(value) else f"{value:.2e}"


def _polynomial(coeffs: tuple[float, ...]) -> str:
    terms = []
    for i, a in enumerate(coeffs):
        power = "" if i == 0 else "·t" if i == 1 else f"·t^{i}"
        sign = "−" if a < 0 else "+"
        terms.append(f"{sign} {abs(a):.4g}{power}")
    return " ".join(terms).removeprefix("+ ")


def sooner(ft: float, linear: float) -> str:
    """Which observer settles first and by what factor, from the two times alone."""
    if ft == linear:
        return "neither settles within the run" if math.isinf(ft) else "both settle at the same time"
    if linear < ft:
        return "the GPIO settles first" + (f", {ft / linear:.3g}× sooner" if math.isfinite(ft) and linear > 0 else "")
    return "the FTSO settles first" + (f", {linear / ft:.3g}× sooner" if math.isfinite(linear) and ft > 0 else "")


def within_bounds(e: Estimate) -> bool | None:
    """Whether the FTSO's floor factor lies in [2, 2^(−r_k/ι)]; None for round-off floors."""
    if e.ft_floor < ROUND_OFF or e.ft_floor_half < ROUND_OFF:
        return None
    return bool(SLACK * 2 <= e.ft_floor_factor <= e.ft_bound / SLACK)


def study_with_figure(design: Design, figure: str = FIGURE) -> tuple[FiniteTimeStudy, dict[str, bytes]]:
    """The study of ``design`` and its figure: one task of the build's pool, which draws the
    figure where the study's runs already are instead of sending them to another worker."""
    study = finite_time_study(design)
    return study, {figure: claim_figure(study)}


def claim_figures(study: FiniteTimeStudy) -> dict[str, Callable[[], bytes]]:
    """The section's figure as a job (path -> the call that draws it)."""
    return {FIGURE: partial(claim_figure, study)}


def finite_time_section(study: FiniteTimeStudy, spec_kind: str, figure: str = FIGURE, joints: str = "") -> Section:
    """The section (its figure: ``claim_figures``, at ``figure``); ``joints``: the joints of
    a multi-joint design whose observer and law it studies, in words."""
    d, b = study.design, study.baseline
    n, m = d.n, d.m
    sec = Section("The finite-time claim: FTSO against GPIO where Assumption 1 holds exactly" + (f", {joints}" if joints else ""), "finite-time")
    where = "" if spec_kind == "chain" else f" (not this spec's {spec_kind} rig: only there is the disturbance exactly what the observer models)"
    x0 = ", ".join(f"{v:g}" for v in initial_state(n))
    sec.para(
        f"Both observers, of {d.name} and of {b.name}, run in their closed loops on the chain x^({n}) = ψ0·u + ξ(t){where}, with the plant's "
        f"input gain equal to ψ0 and ξ(t) = {_polynomial(study.xi_coefficients)}, exactly of degree {m - 1}, sampled exactly; reference "
        f"{study.amplitude:g}·sin(2π·{study.frequency:g}·t), x(0) = ({x0}), {DURATION:g} s at Ts = {study.ts:g} s. Assumption 1 holds exactly, "
        "so what error remains is each observer's discretisation floor. Each estimate's error is relative to the largest |truth| of that "
        f"estimate; its floor is the largest error over the last {FLOOR_WINDOW:g} s; it has settled once its error stays below the threshold, "
        f"{SETTLE_FACTOR:g}× the larger of the two observers' floors, for good."
    )
    rows = []
    for e in study.estimates:
        judged = within_bounds(e)
        rows.append(
            [
                _label(e.label),
                _e(e.threshold),
                _s(e.ft_settle),
                _s(e.linear_settle),
                _e(e.ft_floor),
                _e(e.ft_floor_half),
                f"{e.ft_floor_factor:.3g}",
                f"{e.ft_bound:.3g}",
                "round-off" if judged is None else verdict(judged, "yes", "NO"),
                _e(e.linear_floor),
                f"{e.linear_floor_factor:.3g}",
            ]
        )
    half = study.ts / 2
    sec.table(
        [
            "estimate",
            "threshold",
            "FTSO settles [s]",
            "GPIO settles [s]",
            f"FTSO floor, Ts = {study.ts:g}",
            f"Ts = {half:g}",
            "factor",
            "2^(−r_k/ι)",
            "in [2, 2^(−r_k/ι)]",
            "GPIO floor",
            "factor",
        ],
        rows,
        "Settling times and floors per estimate (errors relative to max|truth|); factor = floor at Ts / floor at Ts/2",
    )
    law_ft, law_lin = study.settle(False, True), study.settle(True, True)
    all_ft, all_lin = study.settle(False, False), study.settle(True, False)
    sec.para(
        f"The estimates the law uses (x̂_0..x̂_{n - 1}, ξ̂_0) settle after {_s(law_ft)} s with the FTSO and {_s(law_lin)} s with the GPIO: "
        f"{sooner(law_ft, law_lin)}. All {n + m} estimates: {_s(all_ft)} s against {_s(all_lin)} s, {sooner(all_ft, all_lin)}."
    )
    sec.para(_floors_compared(study))
    sec.para(_floor_sentence(study))
    sec.figure(
        figure,
        f"Estimation error of every estimate relative to max|truth|, log scale, Ts = {study.ts:g} s: {d.name}'s FTSO and {b.name}'s GPIO; "
        "each point is the largest error over its stretch of samples; dashed: the threshold, dotted: when each settles.",
    )
    return sec


def _floors_compared(study: FiniteTimeStudy) -> str:
    """Where each observer's floor is the lower one, and by how much: a common threshold
    set by one observer's chatter says nothing about the other's accuracy."""
    lower = [(e.label, e.linear_floor / e.ft_floor) for e in study.estimates if e.ft_floor < e.linear_floor]
    higher = [(e.label, e.ft_floor / e.linear_floor) for e in study.estimates if e.ft_floor > e.linear_floor]
    fmt = lambda pairs: ", ".join(f"{_label(label)} ({ratio:.3g}×)" for label, ratio in pairs)  # noqa: E731
    parts = []
    if lower:
        parts.append(f"the FTSO's floor is the lower one for {fmt(lower)}")
    if higher:
        parts.append(f"the GPIO's for {fmt(higher)}, where the threshold is the FTSO's own chatter and the GPIO is far below it")
    if not parts:
        return "Both observers have the same floors."
    return "The floors differ: " + "; ".join(parts) + "."


def _floor_sentence(study: FiniteTimeStudy) -> str:
    first, last = study.estimates[0], study.estimates[-1]
    judged = [(e, within_bounds(e)) for e in study.estimates]
    outside = [_label(e.label) for e, ok in judged if ok is False]
    skipped = [_label(e.label) for e, ok in judged if ok is None]
    lin = [e.linear_floor_factor for e in study.estimates if e.linear_floor_half >= LINEAR_ROUND_OFF]
    text = (
        f"Halving Ts to {study.ts / 2:g} s lowers the FTSO's floor of {_label(first.label)} by a factor {first.ft_floor_factor:.3g} and of "
        f"{_label(last.label)} by {last.ft_floor_factor:.3g}"
    )
    if lin:
        low, high = min(lin), max(lin)
        text += f"; the GPIO's floors by {low:.3g}" + (f" to {high:.3g}" if f"{low:.3g}" != f"{high:.3g}" else "")
    text += (
        ". A floor shrinks by 2 per halving where the forward-Euler observer's first-order lag behind the sampled truth dominates (the GPIO "
        "has only that), and by 2^(−r_k/ι), r_k = 1 + (k − 1)·ι, where the finite-time observer's own chatter does (its error system is "
        "homogeneous of degree ι): "
    )
    text += "every FTSO factor lies between the two" if not outside else f"the factor of {', '.join(outside)} does NOT lie between the two"
    if skipped:
        text += f" ({', '.join(skipped)}: floors at round-off, below {ROUND_OFF:g}, not judged)"
    return text + "."


def _label(estimate: str) -> str:
    """ "x^_0" -> "x̂_0", "xi^_1" -> "ξ̂_1"."""
    stem, index = estimate.split("^_")
    return f"{'ξ' if stem == 'xi' else stem}\u0302_{index}"


def _envelope(t: np.ndarray, error: np.ndarray, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    """The largest error in each of ``buckets`` runs of samples: on a log scale, chatter drawn
    sample by sample is a solid band, and its upper edge is what the floor measures."""
    size = max(1, -(-t.size // buckets))
    count = t.size // size
    tops = error[: count * size].reshape(count, size).max(axis=1)
    return t[: count * size : size], tops


def claim_figure(study: FiniteTimeStudy) -> bytes:
    """Every estimate's error relative to max|truth|, log scale, FTSO and GPIO, one panel each."""
    count = len(study.estimates)
    end = max((t for e in study.estimates for t in (e.ft_settle, e.linear_settle) if math.isfinite(t)), default=DURATION)
    t_max = min(DURATION, max(0.5, 1.5 * end))
    fig, axes = plt.subplots(count, 1, figsize=(9, 1.5 * count + 0.9), sharex=True, squeeze=False)
    inside = study.ft.t <= t_max
    for ax, e, j in zip(axes[:, 0], study.estimates, range(count)):
        for run, label, colour, settle in ((study.ft, "FTSO", "C0", e.ft_settle), (study.linear, "GPIO", "C1", e.linear_settle)):
            ax.semilogy(*_envelope(run.t[inside], run.error[inside, j], _BUCKETS), lw=0.8, color=colour, label=label)
            if math.isfinite(settle):
                ax.axvline(settle, color=colour, ls=":", lw=1)
        ax.axhline(e.threshold, color="k", ls="--", lw=0.7)
        ax.set_ylim(bottom=max(1e-17, 0.1 * min(e.ft_floor, e.linear_floor)))
        ax.set_ylabel(_label(e.label), rotation=0, labelpad=18)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 0].set_xlim(0, t_max)
    title = f"{study.design.name} (FTSO) and {study.baseline.name} (GPIO): |estimate − truth| / max|truth|, largest per {t_max / _BUCKETS * 1e3:.2g} ms"
    fixed_margins(fig, left=1.08, right=0.18, top=0.5, bottom=0.5, hgap=0.31, title=title)
    return png(fig)
