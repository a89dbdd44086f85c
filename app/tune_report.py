"""What ``rftc tune`` writes: the tuned spec as commented TOML, the Pareto figure, the section.

Every number written is a median (with quartiles where there is room) over the stated
realisations; the sentences comparing designs are computed from those medians.
"""

from __future__ import annotations

import copy
import math
from typing import Any

from rftc.designer.errors import SpecError
from rftc.designer.numbers import parse_number
from rftc.document import Cell, Section, verdict
from rftc.figures import _png, fixed_margins, plt
from rftc.sweep_plan import put
from rftc.toml_out import dumps
from rftc.toml_out import value as value_text
from rftc.tune import Candidate, TuneResult, searched_space

PARETO_FIGURE = "figures/tune_pareto.png"


def _g(value: float | None, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _spread(cand: Candidate, metric: str) -> str:
    s = cand.stats[metric]
    if s["median"] is None:
        return "–"
    return f"{_g(s['median'])} [{_g(s['q1'])}, {_g(s['q3'])}]"


def same(a: Any, b: Any) -> bool:
    """Equal as spec values: numbers by value ("7/10" is 0.7), tables and lists item by item."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    try:
        return bool(parse_number(a, "value") == parse_number(b, "value"))
    except SpecError:
        return bool(a == b)


def label(cand: Candidate, base: dict[str, Any] | None = None) -> str:
    """A candidate by its overrides that change the spec, in the spec's own keys."""

    def original(key: str) -> Any:
        node: Any = base
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        return node

    changed = {k: v for k, v in cand.overrides.items() if base is None or not same(original(k), v)}
    if not changed:
        return "the original spec"
    return ", ".join(f"{k} = {v}" for k, v in sorted(changed.items()))


def pareto(cands: list[Candidate]) -> list[Candidate]:
    """The candidates no other beats in both median peak error and median roughness."""
    pts = [c for c in cands if math.isfinite(c.median("peak_error")) and math.isfinite(c.median("roughness"))]
    front = [
        c
        for c in pts
        if not any(
            o.median("peak_error") <= c.median("peak_error")
            and o.median("roughness") <= c.median("roughness")
            and (o.median("peak_error"), o.median("roughness")) != (c.median("peak_error"), c.median("roughness"))
            for o in pts
        )
    ]
    return sorted(front, key=lambda c: c.median("roughness"))


def pareto_figure(result: TuneResult, floor_deg: float | None, sensor: str) -> bytes:
    fig, ax = plt.subplots(figsize=(7.5, 5))
    cands = [c for c in result.candidates if math.isfinite(c.median("peak_error"))]
    ax.scatter([c.median("roughness") for c in cands], [c.median("peak_error") for c in cands], s=14, color="0.6", label=f"candidates ({len(cands)})")
    front = pareto(cands)
    ax.plot([c.median("roughness") for c in front], [c.median("peak_error") for c in front], "-", color="tab:blue", lw=1, label="Pareto front")
    for cand, style, name in ((result.original, "r*", "original"), (result.baseline, "ks", "linear baseline"), (result.chosen, "go", "recommended")):
        if math.isfinite(cand.median("peak_error")):
            ax.plot([cand.median("roughness")], [cand.median("peak_error")], style, ms=10, mfc="none" if name == "recommended" else None, mew=2, label=name)
    if floor_deg:
        ax.axhline(floor_deg, color="tab:red", ls=":", lw=1, label=f"half a count = {floor_deg:.3g}°")
    if result.settings.max_roughness is not None:
        ax.axvline(result.settings.max_roughness, color="tab:orange", ls="--", lw=1, label=f"roughness cap R = {result.settings.max_roughness:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median roughness rms(Δu)/rms(u)")
    ax.set_ylabel("median peak |e| over t ∈ [2, T] s [deg]")
    ax.set_title(f"rftc tune, {sensor}: every candidate (medians over realisations)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fixed_margins(fig, left=0.95, right=0.2, top=0.4, bottom=0.6)
    return _png(fig)


def _ratio(a: float, b: float) -> str:
    return "–" if not (math.isfinite(a) and math.isfinite(b)) or a <= 0 else f"{b / a:.2g}×"


def verdict_sentence(result: TuneResult) -> str:
    c, o, b = result.chosen, result.original, result.baseline
    pe = "peak_error"
    if result.fell_back:
        which = "the original" if c is o else "its linear baseline"
        return (
            f"No candidate beat the better of the original and its baseline under the constraints, so rftc recommends {which} "
            f"(median peak error {_g(c.median(pe))}°, roughness {_g(c.median('roughness'))})."
        )
    return (
        f"The recommended design's median peak error is {_g(c.median(pe))}°: {_ratio(c.median(pe), o.median(pe))} smaller than the original's "
        f"({_g(o.median(pe))}°) and {_ratio(c.median(pe), b.median(pe))} smaller than the baseline's ({_g(b.median(pe))}°), "
        f"at a median roughness of {_g(c.median('roughness'))} (original {_g(o.median('roughness'))}, baseline {_g(b.median('roughness'))})."
    )


def tune_section(result: TuneResult, sensor: str, floor_deg: float | None, big_n: int, base: dict[str, Any]) -> Section:
    s = result.settings
    sec = Section(f"Tuning for a {sensor}", "tune")
    cap = f"median roughness ≤ {s.max_roughness:g}, " if s.max_roughness is not None else ""
    sec.para(
        f"rftc tune tried {len(result.candidates)} certified candidates (budget {s.budget}) under a {sensor}, each scored by its median peak "
        f"error |q − q_r| over the band window, over realisations of the sensor (encoder zero offset, noise seed; the same realisations for "
        f"every candidate). Screening used {math.ceil(s.realisations / 2)} realisations, the finalists {s.realisations}. Constraints: {cap}"
        f"every run bounded, and bounded with the controller and observer built with f·M0 for f = {float(s.gain_interval[0]):g} and "
        f"{float(s.gain_interval[1]):g}. {result.runs} runs in all."
    )
    sec.para("Searched: " + "; ".join(searched_space(big_n)) + ".")
    sec.para(verdict_sentence(result))
    rows: list[list[object]] = []
    shown = [
        result.chosen,
        result.original,
        result.baseline,
        *[c for c in result.candidates if c.finalist and c not in (result.chosen, result.original, result.baseline)],
    ]
    for cand in shown:
        role = "recommended" if cand is result.chosen else cand.origin
        gain = cand.bounded_over_gain
        rows.append(
            [
                role,
                label(cand, base),
                len(cand.rows),
                _spread(cand, "peak_error"),
                _spread(cand, "roughness"),
                f"{cand.stats['stable_fraction']:.0%}",
                Cell("not run") if gain is None else verdict(gain, "yes", "NO"),
            ]
        )
    sec.table(
        ["role", "overrides of the spec", "runs", "peak |e| [deg], median [q1, q3]", "roughness, median [q1, q3]", "bounded", "bounded at both f"],
        rows,
        "The recommendation, the original, its baseline and the other finalists",
    )
    if floor_deg:
        sec.para(f"Half a count, {floor_deg:.3g}°, is the practical floor of the peak error with this encoder.")
    sec.figure(PARETO_FIGURE, "Every candidate's median peak error against its median roughness; the Pareto front joins those no other beats in both.")
    return sec


def tuned_toml(base: dict[str, Any], fixed: dict[str, object], result: TuneResult, sensor: str, big_n: int) -> str:
    """The recommended spec: the original data with the sensor and the chosen overrides applied."""
    data = copy.deepcopy(base)
    overrides = {**fixed, **result.chosen.overrides}
    comments = {}
    for key, value in overrides.items():
        put(data, key, value)
    for key in overrides:
        top = ".".join(key.split(".")[:2])
        node: Any = base
        new: Any = data
        for part in top.split("."):
            node = node.get(part) if isinstance(node, dict) else None
            new = new.get(part) if isinstance(new, dict) else None
        if not same(node, new):
            what = "the sensor tuned for" if top == "rig.sensor" else "tuned"
            comments[top] = f"{what}; was {value_text(node)}" if node is not None else f"{what}; not in the original"
    c, o, b = result.chosen, result.original, result.baseline
    pe, ro = "peak_error", "roughness"
    k = result.settings.realisations
    header = "\n".join(
        [
            f"Tuned by rftc tune for a {sensor}; medians over {k} realisations of the sensor (experiment {result.settings.experiment}).",
            f"  this spec : peak |e| {_g(c.median(pe))} deg, roughness {_g(c.median(ro))}",
            f"  original  : peak |e| {_g(o.median(pe))} deg, roughness {_g(o.median(ro))}",
            f"  baseline  : peak |e| {_g(b.median(pe))} deg, roughness {_g(b.median(ro))}  (linear GPIO/GPI, same poles)",
            verdict_sentence(result),
            f"Searched ({len(result.candidates)} candidates):",
            *(f"  {line}" for line in searched_space(big_n)),
        ]
    )
    return dumps(data, comments, header=header)
