"""The design report: sections of the document model, figures, and every sentence that
states a result (each computed from a measured number, never written ahead of it)."""

from __future__ import annotations

import math
import re

from designer.codegen import pow_calls_per_step
from designer.design import Design
from designer.hurwitz import Certificate
from designer.numbers import format_fraction as ff
from designer.paper_values import ERRATA, printed_values
from verification.checks import DesignReport
from verification.document import Cell, Section, verdict
from verification.figures import experiment_figure, sweep_figure
from verification.suite import Comparison, Suite

PAPER_EXP1 = {"design": (-0.0326, 0.0328), "baseline": (-0.3812, 0.2605)}  # deg, Figs. 3-4
STRICT_FLAGS = "-std=c99 -Wall -Wextra -Wpedantic -Werror -O2 (gcc and clang; header also as C++)"


def _g(value: float | None, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if math.isinf(value) or abs(value) > 1e6:
        return "diverged"
    return f"{value:.{digits}g}"


def _cert_row(label: str, cert: Certificate) -> list[object]:
    return [label, verdict(cert.hurwitz, "Hurwitz", "NOT Hurwitz"), ", ".join(ff(v) for v in cert.first_column), cert.reason]


def design_section(design: Design, spec_text: str) -> list[Section]:
    spec = Section("The spec", "spec")
    spec.pre(spec_text.rstrip())
    sec = Section("The design, derived exactly", "design")
    sec.table(["gain", "exact", "power", "exact"], [[f"c_{i}", ff(c), f"ρ_{i}", ff(r)] for i, (c, r) in enumerate(zip(design.c, design.rho), 1)], "Controller p_c(s) = s^n + c_n s^(n−1) + … + c_1, law eq. (12)")
    sec.table(["gain", "exact", "power of equation k", "exact"], [[f"ℓ_{k}", ff(l), f"k = {k}", ff(p)] for k, (l, p) in enumerate(zip(design.ell, design.varrho), 1)], f"Observer p_o(s) = s^N + ℓ_1 s^(N−1) + … + ℓ_N, ι = {ff(design.spec.observer.iota)}, eq. (11)")
    sec.table(["polynomial", "verdict", "Routh first column", "reason"], [_cert_row("p_c", design.hurwitz_controller), _cert_row("p_o", design.hurwitz_observer)], "Exact Routh–Hurwitz certificates")
    sec.table(["field", "rule", "value", "holds"], [[c.field, c.rule, c.value, verdict(c.holds, "yes", "NO")] for c in design.conditions], "Conditions of the paper")
    for w in design.warnings:
        sec.note(w)
    paper = Section("The paper's printed values", "paper-values")
    rows = printed_values(design)
    if rows:
        paper.table(["paper", "printed", "rftc", "agrees", "note"], [[r.symbol, r.printed, r.derived, verdict(r.agrees, "yes", "NO"), r.note] for r in rows])
    else:
        paper.para("This spec does not have the shape of the paper's design (n = 2, m = 3, bandwidth forms), so there are no printed values to compare.")
    for e in ERRATA:
        paper.note(e)
    return [spec, sec, paper]


def c_section(designs: list[Design], c_files: dict[str, dict[str, str]]) -> Section:
    sec = Section("The generated C", "generated-c")
    rows = []
    for d in designs:
        files = c_files[d.name]
        text = files[f"{d.name}.c"]
        in_text = len(re.findall(r"\bpowf?\(", text))
        rows.append([d.name, ", ".join(sorted(files)), sum(t.count("\n") for t in files.values()), in_text, pow_calls_per_step(d), d.spec.codegen.scalar, d.spec.codegen.scheme])
    sec.table(["design", "files", "lines", "pow in source", "pow per step", "scalar", "scheme"], rows)
    sec.para(f"Compile flags checked by the test suite: {STRICT_FLAGS}. No heap, no globals, only <math.h>. "
             "Step cost is measured by bench/step_cost.py (callgrind instructions and ns per step against CasADi's own codegen); it is not re-measured here.")
    return sec


def verify_section(reports: list[DesignReport]) -> Section:
    sec = Section("Verification: generated C against the CasADi reference", "verification")
    rows = []
    for rep in reports:
        for c in rep.checks:
            result = Cell("info") if c.info else verdict(c.passed)
            rows.append([c.design, c.name, _g(c.value, 3), _g(c.tolerance, 3), result, c.note])
    sec.table(["design", "check", "deviation", "tolerance", "result", "note"], rows, "Experiment 1 (ideal sensor), C in replay and in the closed loop")
    failed = [c for r in reports for c in r.checks if not c.passed]
    sec.para("All checks passed." if not failed else f"{len(failed)} check(s) FAILED: " + "; ".join(f"{c.design}: {c.name}" for c in failed))
    return sec


_METRIC_ROWS = (
    ("stable", "stable"),
    ("band_min_deg", "error band min [deg]"),
    ("band_max_deg", "error band max [deg]"),
    ("band_width_deg", "error band width [deg]"),
    ("rms_error_deg", "rms error [deg]"),
    ("max_abs_u", "max |u| [N m]"),
    ("roughness", "torque roughness rms(Δu)/rms(u)"),
    ("q_estimate_rms_deg", "rms(q̂ − q) [deg]"),
    ("xi_estimate_rms", "rms(ξ̂_0 − ξ) [rad/s²]"),
    ("xi_rms", "rms(ξ) [rad/s²]"),
)


def _metrics_table(sec: Section, comp: Comparison, names: tuple[str, str]) -> None:
    rows = []
    for key, label in _METRIC_ROWS:
        d, b = getattr(comp.design.metrics, key), getattr(comp.baseline.metrics, key)
        if key == "stable":
            rows.append([label, verdict(d, "yes", "NO"), verdict(b, "yes", "NO")])
        else:
            rows.append([label, _g(d), _g(b)])
    sec.table(["metric (t ∈ [2, 6] s)", names[0], names[1]], rows)


def comparison_sentence(comp: Comparison, names: tuple[str, str]) -> str:
    """What the error bands of one experiment show, from the numbers alone."""
    d, b = comp.design.metrics, comp.baseline.metrics
    if not d.stable or not b.stable:
        lost = [n for n, m in zip(names, (d, b)) if not m.stable]
        return f"{' and '.join(lost)} did not stay stable in this run, so no band ratio is given."
    ratio = comp.band_ratio
    assert ratio is not None
    if ratio > 1:
        verdict_text = f"the finite-time design's band is narrower, by a factor {ratio:.3g} in width"
    elif ratio < 1:
        verdict_text = f"the baseline's band is narrower: the design's is {1 / ratio:.3g} times wider"
    else:
        verdict_text = "the bands are equally wide"
    return (f"Error band {names[0]} [{d.band_min_deg:+.4g}, {d.band_max_deg:+.4g}]° (width {d.band_width_deg:.4g}°), "
            f"{names[1]} [{b.band_min_deg:+.4g}, {b.band_max_deg:+.4g}]° (width {b.band_width_deg:.4g}°): {verdict_text}.")


def experiment_sections(suite: Suite) -> tuple[list[Section], dict[str, bytes]]:
    names = (suite.design.name, suite.baseline.name)
    sections, figures = [], {}
    for comp in suite.comparisons:
        sec = Section(comp.title, comp.key)
        _metrics_table(sec, comp, names)
        sec.para(comparison_sentence(comp, names))
        src = f"figures/{comp.key}.png"
        figures[src] = experiment_figure((comp.design.traj, comp.design.xi), (comp.baseline.traj, comp.baseline.xi), comp.title, names)
        sec.figure(src, f"{comp.title}: reference and q, tracking error, torque, q and q̂, ξ̂_0 and the true ξ; {names[0]} left, {names[1]} right.")
        sections.append(sec)
    sections.append(_sweep_section(suite, names, figures))
    return sections, figures


def _sweep_section(suite: Suite, names: tuple[str, str], figures: dict[str, bytes]) -> Section:
    sw = suite.sweep
    sec = Section("Experiment 3: robustness to the input gain (μ̂ = f·μ)", "gain-robustness")
    rows = []
    for comp in sw.comparisons:
        f = float(comp.experiment.gain_factor)
        rows.append([f"{f:g}", verdict(comp.design.metrics.stable, "yes", "NO"), _g(comp.design.metrics.band_width_deg),
                     verdict(comp.baseline.metrics.stable, "yes", "NO"), _g(comp.baseline.metrics.band_width_deg)])
    sec.table(["f", f"{names[0]} stable", "band width [deg]", f"{names[1]} stable", "band width [deg]"], rows, "8°, 1 Hz; controller and observer use f·M0")
    irows = [[f"{names[0]} (nonlinear simulation, bisection)", sw.design_interval.describe(), sw.design_interval.probes],
             [f"{names[1]} (nonlinear simulation, bisection)", sw.baseline_interval.describe(), sw.baseline_interval.probes]]
    if sw.linear_interval is not None:
        irows.append([f"{names[1]} (python-control, linearised sampled loop)", sw.linear_interval.describe(), sw.linear_interval.probes])
    sec.table(["loop", "stable for f in", "runs"], irows, "Largest interval of f around 1 that keeps the loop stable")
    if sw.linear_margins is not None:
        (lo, hi), pm = sw.linear_margins
        sec.para(f"Linear baseline at f = 1: gain margins {_g(lo)} (down) and {_g(hi)} (up), phase margin {_g(pm)}°. "
                 "f scales the loop gain alone (the observer's ψ̂0·u term cancels it), so these margins are the f-interval's edges.")
    for label, comps in ((names[0], "design"), (names[1], "baseline")):
        src = f"figures/gain_sweep_{comps}.png"
        figures[src] = sweep_figure([(float(c.experiment.gain_factor), getattr(c, comps).traj) for c in sw.comparisons], f"{label}: f-sweep (cf. Fig. 7)")
        sec.figure(src, f"{label}: reference and q, error, torque for each f (cf. the paper's Fig. 7).")
    return sec


def _width(band: tuple[float, float]) -> float:
    return band[1] - band[0]


def discussion_section(suite: Suite) -> Section:
    """Where the simulation agrees with the paper and where it does not, from the numbers."""
    names = (suite.design.name, suite.baseline.name)
    sec = Section("What the simulation reproduces, and what it does not", "discussion")
    by_key = {c.key: c for c in suite.comparisons}
    off = by_key.get("offload")
    paper_ratio = _width(PAPER_EXP1["baseline"]) / _width(PAPER_EXP1["design"])
    if off is not None and off.band_ratio is not None:
        d, b = off.design.metrics, off.baseline.metrics
        agree = (off.band_ratio > 1) == (paper_ratio > 1)
        sec.para(
            f"Experiment 1: the paper's hardware bands are [−0.0326, 0.0328]° (RFTC) and [−0.3812, 0.2605]° (GPIC), a width ratio of {paper_ratio:.3g}. "
            f"The simulation gives widths {d.band_width_deg:.3g}° and {b.band_width_deg:.3g}°, a ratio of {off.band_ratio:.3g}: "
            + ("the ranking agrees with the paper" if agree else "the ranking does NOT agree with the paper")
            + f"; the sizes do not (the simulated bands are {_width(PAPER_EXP1['design']) / d.band_width_deg:.3g}× and "
            f"{_width(PAPER_EXP1['baseline']) / b.band_width_deg:.3g}× narrower than the hardware's). The ideal sensor has no noise or "
            "quantisation and the rig no unmodelled dynamics, so only the ratio is a like-for-like comparison."
        )
    enc = next((c for c in suite.comparisons if c.key.startswith("offload_encoder")), None)
    if enc is not None and enc.band_ratio is not None and off is not None:
        dr, br = enc.design.metrics.roughness, enc.baseline.metrics.roughness
        rougher = names[0] if dr > br else names[1]
        sec.para(
            f"With the encoder the band ratio is {enc.band_ratio:.3g} (ideal sensor: {_g(off.band_ratio, 3)}). Torque roughness rms(Δu)/rms(u) is "
            f"{dr:.3g} for {names[0]} and {br:.3g} for {names[1]}: {rougher}'s torque is the rougher. "
            "The fractional powers have unbounded slope at zero error, which is where quantisation steps in q enter the torque."
        )
    onl = by_key.get("onload")
    if onl is not None:
        sec.para("Experiment 2: " + comparison_sentence(onl, names) + " The paper shows this experiment only as figures, without numbers to compare.")
    sw = suite.sweep
    stable_d = [float(c.experiment.gain_factor) for c in sw.comparisons if c.design.metrics.stable]
    unstable_d = [float(c.experiment.gain_factor) for c in sw.comparisons if not c.design.metrics.stable]
    text = (f"Experiment 3: the paper reports accurate tracking for f in [0.85, 5] with the RFTC. In the simulation {names[0]} is stable for f = "
            f"{', '.join(f'{f:g}' for f in stable_d) or 'none'}")
    text += f" and not for f = {', '.join(f'{f:g}' for f in unstable_d)}, so that claim is NOT reproduced here" if unstable_d else ", which reproduces that claim"
    text += (f". Bisection gives the stable intervals {sw.design_interval.describe()} for {names[0]} and {sw.baseline_interval.describe()} for {names[1]}")
    if sw.design_interval.low is not None and sw.baseline_interval.low is not None and sw.design_interval.high is not None and sw.baseline_interval.high is not None:
        wider = (sw.design_interval.high / sw.design_interval.low) > (sw.baseline_interval.high / sw.baseline_interval.low)
        text += f": the {'finite-time design' if wider else 'linear baseline'} tolerates the wider range of f (as a ratio high/low)"
    sec.para(text + ".")
    if sw.linear_interval is not None and sw.baseline_interval.low is not None and sw.linear_interval.low is not None and sw.baseline_interval.high and sw.linear_interval.high:
        sec.para(
            f"The linear prediction for {names[1]} (python-control, plant linearised about q = 0 while moving, Coulomb friction's slope taken as zero) is "
            f"{sw.linear_interval.describe()}, against {sw.baseline_interval.describe()} in the nonlinear simulation: edges within "
            f"{100 * abs(sw.linear_interval.low / sw.baseline_interval.low - 1):.2g} % and {100 * abs(sw.linear_interval.high / sw.baseline_interval.high - 1):.2g} %."
        )
    rig = suite.design.spec.rig
    if rig is not None:
        m0 = 1 / suite.design.spec.psi0
        sec.note(
            f"The rig is an interpretation (DESIGN.md §4): the paper's manipulator is unpublished, and M0 = {float(m0):.4g} kg·m² cannot be the "
            f"inertia of a {float(rig.link_mass):g} kg, {float(rig.link_length):g} m link ({float(rig.link_mass * rig.link_length**2 / 3):.3g} kg·m²), "
            f"so M0 is read as the inertia seen through a reduction of {float(rig.reduction(m0)):.4g}; the simulated plant has a true inertia of "
            f"{float(rig.inertia_ratio):g}·M0, viscous and smoothed Coulomb friction, and {len(rig.disturbance)} sinusoidal disturbance torque(s) "
            "chosen by us. The numbers speak for that model, not for the paper's hardware."
        )
    if any("(1−δ, 1)" in w for w in suite.design.warnings):
        sec.note("Finite-time stability of the law holds for ρ in some (1−δ, 1) the theorem does not compute: the runs above are evidence for this ρ on this rig, not a proof.")
    return sec
