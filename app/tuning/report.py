"""What ``rftc tune`` writes: the fronts as a table and a figure, the verdict, the two specs.

Every number in a table or a sentence is a median (with quartiles) over the fresh
realisations (``rftc.tuning.search``, step 5); the search's and the validation's medians choose, they are not reported
except in the column that says so.
"""

from __future__ import annotations

import copy
import math
from typing import Any

from rftc.designer.targets import BANNER_MARK
from rftc.output.figures import _png, fixed_margins, plt
from rftc.output.toml_out import dumps
from rftc.reporting.document import Cell, Section, verdict
from rftc.sweeps.plan import put
from rftc.tuning.families import FAMILIES, edges
from rftc.tuning.search import VALIDATE, VALIDATION_FACTOR, Design, TuneResult, split

PARETO_FIGURE = "figures/tune_pareto.png"
COLOURS = {"finite-time": "tab:blue", "linear": "tab:orange"}


def article(words: str) -> str:
    """ "a 2^14-count encoder", "an ideal sensor"."""
    return ("an " if words[:1] in "aeiou" else "a ") + words


def _g(value: float | None, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def spread(d: Design, metric: str, fresh: bool = True) -> str:
    s = d.stats(fresh)[metric]
    if s["median"] is None:
        return "–"
    return f"{_g(s['median'])} [{_g(s['q1'])}, {_g(s['q3'])}]"


def describe(d: Design) -> str:
    """A design in the searched parameters (the spec keys are in the tuned specs)."""
    if not d.overrides or "variant" in d.overrides:
        return "the spec as given" if d.family == "given" else "the spec's poles, ι = 0, ρ = 1 (the paper's linear baseline)"
    o = d.overrides
    obs, ctrl = o["observer.poles"], o["controller.poles"]
    assert isinstance(obs, dict) and isinstance(ctrl, dict)
    kappa = f", κ {obs['kappa']}" if "kappa" in obs else ""
    ft = f", ι = {o['observer.iota']}, ρ = {o['controller.rho']}" if d.family == "finite-time" else ""
    return f"m = {o['disturbance.order']}, ω_o = {obs['bandwidth']} (ζ {obs['damping']}{kappa}), ω_c = {ctrl['bandwidth']} (ζ {ctrl['damping']}){ft}"


def edge_warnings(result: TuneResult) -> list[str]:
    """One sentence per chosen design that sits on an edge of the searched ranges."""
    out = []
    for f in FAMILIES:
        on = edges(result.chosen[f].params, f, result.bounds, result.plant_order)
        if on:
            out.append(f"The {f} choice sits on an edge of the searched ranges ({'; '.join(on)}): the range, not the loop, may have chosen it.")
    return out


def pareto_figure(result: TuneResult, floor_deg: float | None, sensor: str) -> bytes:
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for f in FAMILIES:
        tried = [d for d in result.trials[f] if d.feasible()]
        ax.scatter(
            [d.median("roughness") for d in tried],
            [d.median("peak_error") for d in tried],
            s=8,
            color=COLOURS[f],
            alpha=0.25,
            label=f"{f} trials ({len(tried)}, search)",
        )
        front = [d for d in result.fronts[f] if d.feasible(True)]
        xs = [d.median("roughness", True) for d in front]
        ys = [d.median("peak_error", True) for d in front]
        lo = [y - d.stats(True)["peak_error"]["q1"] for y, d in zip(ys, front)]
        hi = [d.stats(True)["peak_error"]["q3"] - y for y, d in zip(ys, front)]
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o-", color=COLOURS[f], ms=4, lw=1, capsize=2, label=f"{f} front (fresh runs, median and IQR)")
        c = result.chosen[f]
        if c.feasible(True):
            ax.plot(
                [c.median("roughness", True)], [c.median("peak_error", True)], "s", ms=11, mfc="none", mew=2, color=COLOURS[f], label=f"{f}, chosen at the cap"
            )
    for d, style in ((result.given, "r*"), (result.baseline, "kx")):
        if d.feasible(True):
            ax.plot([d.median("roughness", True)], [d.median("peak_error", True)], style, ms=10, mew=2, label=d.family)
    if floor_deg:
        ax.axhline(floor_deg, color="tab:red", ls=":", lw=1, label=f"half a count = {floor_deg:.3g}°")
    ax.axvline(result.settings.max_roughness, color="0.3", ls="--", lw=1, label=f"roughness cap R = {result.settings.max_roughness:g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median roughness rms(Δu)/rms(u)")
    ax.set_ylabel("median peak |e| over the band window [deg]")
    ax.set_title(f"rftc tune, {sensor}: the two families' fronts", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6.5)
    fixed_margins(fig, left=0.95, right=0.2, top=0.4, bottom=0.6)
    return _png(fig)


def front_rows(result: TuneResult) -> list[list[object]]:
    rows: list[list[object]] = []
    for f in FAMILIES:
        for d in result.fronts[f]:
            rows.append(
                [
                    f,
                    "chosen" if d is result.chosen[f] else "",
                    describe(d),
                    _g(d.median("peak_error")),
                    spread(d, "peak_error"),
                    spread(d, "roughness"),
                    _g(d.median("max_abs_u", True)),
                ]
            )
    return rows


FRONT_HEADER = ["family", "", "design", "peak |e| [deg], search", "peak |e| [deg], fresh: median [q1, q3]", "roughness, fresh", "max |u|, fresh"]


def tune_section(result: TuneResult, sensor: str, floor_deg: float | None) -> Section:
    s = result.settings
    sec = Section(f"Tuning for {article(sensor)}", "tune")
    n = {f: len(result.trials[f]) for f in FAMILIES}
    sec.para(
        f"rftc tune searched two families with the same budget ({s.budget} trials each: Optuna's multi-objective TPE, then {split(s.budget)[1]} trials "
        f"of refinement: the best trade-offs scaled to the cap, then local 3 × 3 grids in ω_o × ω_c around the best at the cap): the finite-time family "
        f"({n['finite-time']} trials) and the linear family ι = 0, ρ = 1 ({n['linear']} trials). Each trial ran {s.realisations} realisations of the sensor "
        f"(encoder zero offset, noise seed; the same for every trial); each family's {VALIDATE} best at the cap ran on {VALIDATION_FACTOR * s.realisations} "
        f"more before the choice (the finite-time family's with the linear choice among them, the design it contains). Each family's Pareto front of median peak error against median roughness "
        f"(at most {len(result.fronts['linear'])} points shown), the spec as given and its paper-gains linear baseline were then run on "
        f"{s.fresh_realisations} fresh realisations (new offsets and seeds); every number below comes from those fresh runs. {result.runs} runs in all."
    )
    for f in FAMILIES:
        sec.para(f"Searched, {f}: " + "; ".join(result.bounds.words(f)) + ".")
    if result.scenarios:
        plants = "; ".join(", ".join(f"{k} = {v}" for k, v in scen.items()) or "the spec's own rig" for scen in result.scenarios)
        sec.para(
            f"Robust tuning: every design ran on each of {len(result.scenarios)} plants of the uncertainty set ({plants}), each with the same "
            "realisations; a realisation's score is its worst case over the plants (largest peak error and roughness, bounded only if every plant "
            "stayed bounded), and every median and quartile below is of those worst cases."
        )
    v = result.verdict
    sec.para(v.words(result.chosen["finite-time"], result.chosen["linear"], s.max_roughness))
    for w in edge_warnings(result):
        sec.para(w)
    sec.table(
        FRONT_HEADER,
        front_rows(result),
        "Each family's front (least rough first); chosen: the least peak error at roughness ≤ R on the search's and the validation's realisations",
    )
    rows: list[list[object]] = []
    for role, d in (
        ("tuned finite-time", result.chosen["finite-time"]),
        ("tuned linear", result.chosen["linear"]),
        ("the spec as given", result.given),
        ("paper-gains linear baseline", result.baseline),
    ):
        gain = d.bounded_over_gain
        rows.append(
            [
                role,
                describe(d),
                spread(d, "peak_error"),
                spread(d, "roughness"),
                _g(d.median("max_abs_u", True)),
                f"{d.stats(True)['stable_fraction']:.0%}",
                Cell("not run") if gain is None else verdict(gain, "yes", "NO"),
            ]
        )
    lo, hi = (float(g) for g in s.gain_interval)
    sec.table(
        ["design", "parameters", "peak |e| [deg], median [q1, q3]", "roughness", "max |u|", "bounded", f"bounded at f = {lo:g}, {hi:g}"],
        rows,
        "The two tuned designs beside the spec as given and its paper-gains baseline (fresh runs)",
    )
    if floor_deg:
        sec.para(f"Half a count, {floor_deg:.3g}°, is the practical floor of the peak error with this encoder.")
    sec.figure(PARETO_FIGURE, "The trials (search medians) and each family's front re-run on fresh realisations (median and quartiles of the peak error).")
    return sec


def _data(result: TuneResult, base: dict[str, Any], fixed: dict[str, object], d: Design) -> dict[str, Any]:
    data = copy.deepcopy(base)
    for where in ("controller", "observer"):
        for key in ("gains", "poles"):
            data.get(where, {}).pop(key, None)
    for key, value in {**fixed, **d.overrides}.items():
        put(data, key, value)
    return data


def comparison_table(d: Design) -> dict[str, object]:
    """The ``[comparison]`` table of a tuned spec: the tuned linear peer, in the spec's own keys."""
    o = d.overrides
    return {
        "kind": "tuned-linear",
        "disturbance_order": o["disturbance.order"],
        "controller": {"poles": o["controller.poles"]},
        "observer": {"poles": o["observer.poles"]},
    }


def tuned_toml(result: TuneResult, base: dict[str, Any], fixed: dict[str, object], sensor: str, family: str, cap_note: str = "") -> str:
    """The tuned spec of ``family``'s chosen design, commented with what it was measured at."""
    d = result.chosen[family]
    data = _data(result, base, fixed, d)
    data["comparison"] = comparison_table(result.chosen["linear"])
    comments = {
        "disturbance.order": f"tuned (was {base.get('disturbance', {}).get('order')})",
        "observer.iota": "tuned" if family == "finite-time" else "the linear GPIO",
        "controller.rho": "tuned" if family == "finite-time" else "the linear GPI law",
        "observer.poles": "tuned",
        "controller.poles": "tuned",
        "rig.sensor": "the sensor tuned for",
        "comparison.kind": "the build report compares against this linear design tuned for the same sensor",
    }
    ft, lin = result.chosen["finite-time"], result.chosen["linear"]
    k = result.settings.fresh_realisations
    header = [
        f"{BANNER_MARK} tune for {article(sensor)}: the {family} family's design at roughness <= {result.settings.max_roughness:g}.",
        f"Medians [quartiles] over {k} fresh realisations of the sensor (experiment {result.settings.experiment})"
        + (f", each the worst case over {len(result.scenarios)} plants of the uncertainty set:" if result.scenarios else ":"),
        f"  tuned finite-time : peak |e| {spread(ft, 'peak_error')} deg, roughness {spread(ft, 'roughness')}",
        f"  tuned linear      : peak |e| {spread(lin, 'peak_error')} deg, roughness {spread(lin, 'roughness')}",
        f"  the spec as given : peak |e| {spread(result.given, 'peak_error')} deg, roughness {spread(result.given, 'roughness')}",
        f"  paper baseline    : peak |e| {spread(result.baseline, 'peak_error')} deg, roughness {spread(result.baseline, 'roughness')}",
        *_wrap(result.verdict.words(ft, lin, result.settings.max_roughness)),
        *(_wrap(cap_note) if cap_note else []),
    ]
    return dumps(data, comments, header="\n".join(header))


def _wrap(text: str, width: int = 100) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return [*lines, line] if line else lines
