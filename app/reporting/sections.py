"""The design report: sections of the document model, figures, and every sentence that
states a result (each computed from a measured number, never written ahead of it)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from functools import partial

from rftc.designer.design import Design
from rftc.designer.hurwitz import Certificate
from rftc.designer.joints import JointsDesign
from rftc.designer.numbers import format_fraction as ff
from rftc.designer.spec.model import Spec
from rftc.designer.targets.c99.target import STRICT_CFLAGS
from rftc.output.figures import curves
from rftc.reporting.compare_figures import ARM_LABELS, joint_figure, sweep_limits
from rftc.reporting.compare_figures import experiment_figure as compared_figure
from rftc.reporting.compare_figures import sweep_figure as compared_sweep_figure
from rftc.reporting.document import Cell, Section, verdict
from rftc.verification.checks.verify import VerificationReport
from rftc.verification.experiments import GAIN_FACTORS, arm_kind, joint_metrics
from rftc.verification.paper_facts import ERRATA, PAPER_EXP1_BANDS, PAPER_EXP3_RANGE, PAPER_KIND, PAPER_REFERENCE, is_paper_design, printed_values
from rftc.verification.plants.model import PlantKind
from rftc.verification.studies.metrics import RunMetrics
from rftc.verification.studies.suite import Comparison, Study, Suite, comparison_keys, describe


def _g(value: float | None, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}g}"


def _m(metrics: RunMetrics, key: str) -> str:
    """A metric's cell: 'diverged' for a diverged run, the number otherwise."""
    return "diverged" if metrics.diverged else _g(getattr(metrics, key))


def _cert_row(label: str, cert: Certificate) -> list[object]:
    return [label, verdict(cert.hurwitz, "Hurwitz", "NOT Hurwitz"), ", ".join(ff(v) for v in cert.first_column), cert.reason]


def design_section(design: Design, spec_text: str) -> list[Section]:
    spec = Section("The spec", "spec")
    spec.pre(spec_text.rstrip())
    sec = Section("The design, derived exactly", "design")
    sec.table(
        ["gain", "exact", "power", "exact"],
        [[f"c_{i}", ff(c), f"ρ_{i}", ff(r)] for i, (c, r) in enumerate(zip(design.c, design.rho), 1)],
        "Controller p_c(s) = s^n + c_n s^(n−1) + … + c_1, law eq. (12)",
    )
    sec.table(
        ["gain", "exact", "power of equation k", "exact"],
        [[f"ℓ_{k}", ff(ell), f"k = {k}", ff(p)] for k, (ell, p) in enumerate(zip(design.ell, design.varrho), 1)],
        f"Observer p_o(s) = s^N + ℓ_1 s^(N−1) + … + ℓ_N, ι = {ff(design.spec.observer.iota)}, eq. (11)",
    )
    sec.table(
        ["polynomial", "verdict", "Routh first column", "reason"],
        [_cert_row("p_c", design.hurwitz_controller), _cert_row("p_o", design.hurwitz_observer)],
        "Exact Routh–Hurwitz certificates",
    )
    sec.table(
        ["field", "rule", "value", "holds"], [[c.field, c.rule, c.value, verdict(c.holds, "yes", "NO")] for c in design.conditions], "Conditions of the paper"
    )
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


def joints_design_sections(design: JointsDesign, spec_text: str) -> list[Section]:
    """:func:`design_section` of every joint (the spec once, first), each titled with its joint."""
    spec, *_ = design_section(design.joints[0], spec_text)
    out = [spec]
    for j, d in enumerate(design.joints):
        _, derived, paper = design_section(d, spec_text)
        for sec in (derived, paper):
            sec.title, sec.anchor = f"{sec.title}, joint {j}", f"{sec.anchor}-joint{j}"
        out += [derived, paper]
    return out


def c_section(designs: list[Design] | list[JointsDesign], c_facts: dict[str, dict]) -> Section:
    sec = Section("The generated C", "generated-c")
    rows = []
    for d in designs:
        f = c_facts[d.name]
        rows.append([d.name, ", ".join(f["files"]), f["lines"], f["pow_in_source"], f["pow_calls_per_step"], d.spec.codegen.scalar, d.spec.codegen.scheme])
    sec.table(["design", "files", "lines", "pow in source", "pow per step", "scalar", "scheme"], rows)
    sec.para(
        f"The test suite compiles every variant with {' '.join(STRICT_CFLAGS)} (gcc, and clang where installed; the header also as C++). "
        "No heap, no globals, only <math.h>. Step cost is measured by bench/step_cost.py (callgrind instructions and ns per step "
        "against CasADi's own codegen); it is not re-measured here."
    )
    for d in designs:
        if d.spec.codegen.tunable:
            setters = ", ".join(f"{d.name}_set_{p.replace('.', '_')}" for p in d.spec.codegen.tunable)
            sec.para(
                f"{d.name} is tunable at run time (codegen.tunable: {', '.join(d.spec.codegen.tunable)}): {setters} recompute the gains "
                "from the symbolic formulas and refuse values outside the certified set (every positive value). The verification "
                "below is at the spec's values; rftc verify --set checks the C at another value against the reference regenerated there."
            )
    return sec


def c_facts(designs: list[Design] | list[JointsDesign], c_files: dict[str, dict[str, str]]) -> dict[str, dict]:
    """Files, lines and pow calls of each design's C, for the report and results.json (a
    multi-joint step's pow calls: its joints' laws' and observers', summed)."""
    from rftc.designer.targets.c99.printer import call_sites
    from rftc.designer.targets.c99.target import pow_calls_per_step

    def per_step(d: Design | JointsDesign) -> int:
        return sum(pow_calls_per_step(j) for j in d.joints) if isinstance(d, JointsDesign) else pow_calls_per_step(d)

    return {
        d.name: {
            "files": sorted(c_files[d.name]),
            "lines": sum(t.count("\n") for t in c_files[d.name].values()),
            "pow_in_source": call_sites(c_files[d.name][f"{d.name}.c"], d.name, "pow"),
            "pow_calls_per_step": per_step(d),
        }
        for d in designs
    }


def verify_section(reports: list[VerificationReport]) -> Section:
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


def _metric_rows(kind: PlantKind) -> tuple[tuple[str, str], ...]:
    """(RunMetrics field, row label) in the kind's words and units."""
    out, inp, sym = kind.output, kind.input, kind.output.symbol
    xi = f" [{kind.xi_unit}]" if kind.xi_unit else ""
    return (
        ("stable", "stable (bounded over the run)"),
        ("band_min", out.label("error band min")),
        ("band_max", out.label("error band max")),
        ("band_width", out.label("error band width")),
        ("rms_error", out.label("rms error")),
        ("max_abs_u", inp.label("max |u|")),
        ("roughness", f"{inp.quantity} roughness rms(Δu)/rms(u)"),
        ("estimate_rms", out.label(f"rms({sym}\u0302 − {sym})")),
        ("xi_estimate_rms", f"rms(ξ̂_0 − ξ){xi}"),
        ("xi_rms", f"rms(ξ){xi}"),
    )


def _metrics_table(sec: Section, comp: Comparison, names: tuple[str, str], kind: PlantKind) -> None:
    rows = []
    for key, label in _metric_rows(kind):
        if key == "stable":
            rows.append([label, verdict(comp.design.metrics.stable, "yes", "NO"), verdict(comp.baseline.metrics.stable, "yes", "NO")])
        else:
            rows.append([label, _m(comp.design.metrics, key), _m(comp.baseline.metrics, key)])
    lo, hi = comp.experiment.band_window
    sec.table(
        [f"metric (t ∈ [{lo:g}, {hi:g}] s)", names[0], names[1]],
        rows,
        "stable = every sample finite and |error| below the reference amplitude over the window (bounded over this run, not a proof)",
    )


def comparison_sentence(comp: Comparison, names: tuple[str, str], unit: str) -> str:
    """What the error bands of one experiment show, from the numbers alone; ``unit`` follows each number."""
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
    return (
        f"Error band {names[0]} [{d.band_min:+.4g}, {d.band_max:+.4g}]{unit} (width {d.band_width:.4g}{unit}), "
        f"{names[1]} [{b.band_min:+.4g}, {b.band_max:+.4g}]{unit} (width {b.band_width:.4g}{unit}): {verdict_text}."
    )


SWEEP_FIGURES = {"design": "gain_sweep_design", "baseline": "gain_sweep_baseline"}


def figure_path(key: str) -> str:
    return f"figures/{key}.png"


def figure_paths(spec: Spec) -> list[str]:
    """Every figure the report writes for ``spec`` (known before anything runs)."""
    from rftc.reporting.finite_time import FIGURE

    return [figure_path(k) for k in (*comparison_keys(spec), *SWEEP_FIGURES.values())] + [FIGURE]


FigureJobs = dict[str, Callable[[], bytes]]  # figure path -> the call that draws it (PNG bytes)


def experiment_sections(suite: Suite) -> tuple[list[Section], FigureJobs]:
    """The experiments' sections, and the figures they show as jobs (independent of each
    other: the build draws them on its pool)."""
    names = (suite.design.name, suite.baseline.name)
    kind = suite.kind
    sym, hat = kind.output.symbol, f"{kind.output.symbol}\u0302"
    sections: list[Section] = []
    figures: FigureJobs = {}
    for comp in suite.comparisons:
        sec = Section(comp.title, comp.key)
        _metrics_table(sec, comp, names, kind)
        sec.para(comparison_sentence(comp, names, kind.output.inline))
        src = figure_path(comp.key)
        figures[src] = partial(
            compared_figure,
            curves(comp.design.traj, comp.design.xi),
            curves(comp.baseline.traj, comp.baseline.xi),
            comp.title,
            names,
            kind,
            comp.experiment.band_window,
            comp.experiment.amplitude_model,
        )
        sec.figure(
            src,
            f"{comp.title}: reference and {sym}; tracking error, {kind.input.quantity} and {hat} − {sym} over the steady window; "
            f"error and {kind.input.quantity} over the start-up; ξ̂_0 and the true ξ. {names[0]} left, {names[1]} right, on the same axes.",
        )
        sections.append(sec)
    sections.append(_sweep_section(suite, names, figures))
    return sections, figures


def _sweep_section(suite: Suite, names: tuple[str, str], figures: FigureJobs) -> Section:
    sw = suite.sweep
    sec = Section(f"Experiment 3: robustness to the input gain (the controller with {suite.kind.detuning[0]})", "gain-robustness")
    rows = []
    for comp in sw.comparisons:
        f = float(comp.experiment.gain_factor)
        rows.append(
            [
                f"{f:g}",
                verdict(comp.design.metrics.stable, "yes", "NO"),
                _m(comp.design.metrics, "band_width"),
                verdict(comp.baseline.metrics.stable, "yes", "NO"),
                _m(comp.baseline.metrics, "band_width"),
            ]
        )
    exp3 = sw.comparisons[0].experiment
    width = suite.kind.output.label("band width")
    detuned, kept = suite.kind.detuning
    sec.table(
        ["f", f"{names[0]} stable", width, f"{names[1]} stable", width],
        rows,
        f"{describe(exp3)}; controller and observer use {detuned}, the plant keeps {kept}",
    )
    irows = [
        [f"{names[0]} (nonlinear simulation, bisection)", sw.design_interval.describe(), sw.design_interval.probes],
        [f"{names[1]} (nonlinear simulation, bisection)", sw.baseline_interval.describe(), sw.baseline_interval.probes],
    ]
    if sw.linear_interval is not None:
        irows.append([f"{names[1]} (python-control, linearised sampled loop)", sw.linear_interval.describe(), sw.linear_interval.probes])
    sec.table(
        ["loop", "stable for f in", "runs"],
        irows,
        "Largest interval of f around 1 over which the loop stays bounded (experiment 3's run), and the linear prediction",
    )
    if sw.linear_margins is not None:
        (lo, hi), pm = sw.linear_margins
        sec.para(
            f"Linear baseline at f = 1 (frequency response): gain margins {_g(lo)} (down) and {_g(hi)} (up), phase margin {_g(pm)}°. "
            "f scales the loop gain alone (the observer's ψ̂0·u term cancels it), so the gain margins should be the predicted interval's "
            "edges; the eigenvalue bisection above is an independent computation of the same edges."
        )
    window, amplitude = exp3.band_window, exp3.amplitude_model
    drawn = {comps: [(float(c.experiment.gain_factor), curves(getattr(c, comps).traj)[0]) for c in sw.comparisons] for comps in ("design", "baseline")}
    limits = sweep_limits([traj for runs in drawn.values() for _, traj in runs], window, suite.kind.output.scale)
    for label, comps in ((names[0], "design"), (names[1], "baseline")):
        src = figure_path(SWEEP_FIGURES[comps])
        figures[src] = partial(compared_sweep_figure, drawn[comps], f"{label}: f-sweep (cf. Fig. 7)", suite.kind, window, amplitude, limits)
        sec.figure(
            src,
            f"{label}: reference and {suite.kind.output.symbol}; error and {suite.kind.input.quantity} over the steady window, on the scale "
            f"of both loops' figures, for each f (cf. the paper's Fig. 7); a diverged run is marked, not drawn.",
        )
    return sec


def _width(band: tuple[float, float]) -> float:
    return band[1] - band[0]


def _paper_comparable(suite: Suite, comp: Comparison) -> bool:
    exp = comp.experiment
    return exp.kind == PAPER_KIND and is_paper_design(suite.design) and (exp.amplitude, exp.frequency) == PAPER_REFERENCE


def _exp1_paragraph(suite: Suite, off: Comparison, names: tuple[str, str]) -> str:
    d, b = off.design.metrics, off.baseline.metrics
    rftc, gpic = PAPER_EXP1_BANDS["RFTC"], PAPER_EXP1_BANDS["GPIC"]
    paper_ratio = _width(gpic) / _width(rftc)
    assert off.band_ratio is not None
    agree = (off.band_ratio > 1) == (paper_ratio > 1)
    return (
        f"Experiment 1: the paper's hardware bands are [{rftc[0]}, {rftc[1]}]° (RFTC) and [{gpic[0]}, {gpic[1]}]° (GPIC), a width ratio of "
        f"{paper_ratio:.3g}. The simulation gives widths {d.band_width:.3g}° and {b.band_width:.3g}°, a ratio of {off.band_ratio:.3g}: "
        + ("the ranking agrees with the paper" if agree else "the ranking does NOT agree with the paper")
        + f", the sizes do not (the simulated bands are {_width(rftc) / d.band_width:.3g}× and {_width(gpic) / b.band_width:.3g}× "
        "narrower than the hardware's), and the ratio differs too. The simulated sensor has no noise and the rig no unmodelled dynamics, "
        "so neither the sizes nor the ratio are a like-for-like comparison with the hardware."
    )


def _exp3_paragraph(suite: Suite, names: tuple[str, str], compare_paper: bool) -> str:
    sw = suite.sweep
    tested = [float(c.experiment.gain_factor) for c in sw.comparisons]
    bounded = [f for f, c in zip(tested, sw.comparisons) if c.design.metrics.stable]
    lost = [f for f in tested if f not in bounded]
    fmt = lambda fs: ", ".join(f"{f:g}" for f in fs) or "none"  # noqa: E731
    text = f"Experiment 3: in the simulation {names[0]} stays bounded for f = {fmt(bounded)}"
    text += f" and not for f = {fmt(lost)}" if lost else ""
    if compare_paper:
        lo, hi = (float(v) for v in PAPER_EXP3_RANGE)
        covered = sw.design_interval.contains(lo) and sw.design_interval.contains(hi)
        text += (
            f". The paper reports accurate tracking with the RFTC for f from {lo:g} to {hi:g}; here the bounded interval "
            f"{sw.design_interval.describe()} " + ("covers that range" if covered else "does NOT cover that range, so the claim is NOT reproduced")
        )
    text += f". Bisection gives the intervals {sw.design_interval.describe()} for {names[0]} and {sw.baseline_interval.describe()} for {names[1]}"
    di, bi = sw.design_interval, sw.baseline_interval
    if None not in (di.low, di.high, bi.low, bi.high):
        wider = di.high / di.low > bi.high / bi.low
        text += f"; the {'finite-time design' if wider else 'linear baseline'} tolerates the wider range (as a ratio high/low)"
    return text + f". The edges are those of a {float(sw.comparisons[0].experiment.duration):g} s run: a slower divergence would count as bounded."


def discussion_section(suite: Suite) -> Section:
    """Where the simulation agrees with the paper and where it does not, from the numbers."""
    names = (suite.design.name, suite.baseline.name)
    sec = Section("What the simulation reproduces, and what it does not", "discussion")
    by_key = {c.key: c for c in suite.comparisons}
    off = by_key["offload"]
    compare_paper = _paper_comparable(suite, off)
    if off.experiment.kind != PAPER_KIND:
        sec.para(f"The paper measured its design on a {PAPER_KIND}; this spec's rig is the {suite.kind.key}, so the paper's numbers are not compared.")
    elif not compare_paper:
        sec.para("This spec is not the paper's design with the paper's reference (5°, 1 Hz), so the paper's measured numbers are not compared.")
    elif off.band_ratio is not None:
        sec.para(_exp1_paragraph(suite, off, names))
    enc = next((c for c in suite.comparisons if c.key.startswith("offload_encoder")), None)
    if enc is not None and enc.band_ratio is not None:
        dr, br = enc.design.metrics.roughness, enc.baseline.metrics.roughness
        rougher, ratio = (names[0], dr / br) if dr > br else (names[1], br / dr)
        inp = suite.kind.input.quantity
        sec.para(
            f"With the encoder the band ratio is {enc.band_ratio:.3g} (ideal sensor: {_g(off.band_ratio, 3)}). {inp.capitalize()} roughness "
            f"rms(Δu)/rms(u) is {dr:.3g} for {names[0]} and {br:.3g} for {names[1]}: {rougher}'s {inp} is {ratio:.3g} times rougher."
        )
    if compare_paper:
        sec.para("Experiment 2: the paper shows it only as figures, without numbers to compare; the measured bands are in its section.")
    sec.para(_exp3_paragraph(suite, names, compare_paper))
    sw = suite.sweep
    li, bi = sw.linear_interval, sw.baseline_interval
    if li is not None and None not in (li.low, li.high, bi.low, bi.high):
        sec.para(
            f"The linear prediction for {names[1]} (python-control, {suite.kind.linearisation}) "
            f"is {li.describe()}, against {bi.describe()} in the nonlinear simulation: edges within "
            f"{100 * abs(li.low / bi.low - 1):.1f} % and {100 * abs(li.high / bi.high - 1):.1f} %."
        )
    sec.note(suite.kind.describe_rig(suite.design.spec))
    if any("(1−δ, 1)" in w for w in suite.design.warnings):
        sec.note(
            "Finite-time stability of the law holds for ρ in some (1−δ, 1) the theorem does not compute: the runs above are evidence for this ρ on this rig, not a proof."
        )
    return sec


DEG = 180 / math.pi


def arm_tables(study: Study, design: JointsDesign) -> tuple[list[dict], list[dict]]:
    """Per experiment and joint, the peak error and roughness of every variant of the
    study; per gain factor f, every joint's peak error: the rows of the report and of
    results.json."""
    ts = float(design.spec.ts)
    rows = []
    for exp in study.runs["design"]:
        metrics = {label: joint_metrics(runs[exp], ts, study.window) for label, runs in study.runs.items()}
        for j in range(design.J):
            d, c, lin, lc = metrics["design"][j], metrics["decentralised"][j], metrics["linear"][j], metrics["linear_decentralised"][j]
            rows.append(
                {
                    "experiment": exp,
                    "joint": j,
                    "design_deg": d.peak_error * DEG,
                    "decentralised_deg": c.peak_error * DEG,
                    "linear_deg": lin.peak_error * DEG,
                    "linear_decentralised_deg": lc.peak_error * DEG,
                    "ratio": d.peak_error / lin.peak_error if lin.peak_error > 0 else math.nan,
                    "design_roughness": d.roughness,
                    "decentralised_roughness": c.roughness,
                    "linear_roughness": lin.roughness,
                }
            )
    amplitude = [float(jt.reference.amplitude) for jt in design.spec.rig.joints]
    gain = []
    for f, run in study.gain.items():
        ms = joint_metrics(run, ts, study.window)
        gain.append({"f": f, "peaks_deg": [m.peak_error * DEG for m in ms], "stable": all(m.finite and m.peak_error * DEG < a for m, a in zip(ms, amplitude))})
    return rows, gain


def joint_figure_path(j: int) -> str:
    return figure_path(f"joint{j}")


def arm_experiment_sections(study: Study, design: JointsDesign, rows: list[dict], gain: list[dict]) -> tuple[list[Section], FigureJobs]:
    """The arm's experiments (per joint), experiment 3 and the figure of each joint."""
    sensor = design.spec.rig.sensor
    lo, hi = study.window
    sections: list[Section] = []
    titles = {"offload": "Experiment 1: offload", "onload": "Experiment 2: onload (each joint's [[rig.joints]] load)"}
    for exp in study.runs["design"]:
        sec = Section(f"{titles.get(exp, exp)}, {sensor.describe()}", exp)
        sec.table(
            [
                "joint",
                *(f"{ARM_LABELS[k]} [deg]" for k in ARM_LABELS),
                "ratio design / linear",
                *(f"roughness {k}" for k in ("design", "decentralised", "linear")),
            ],
            [
                [
                    r["joint"],
                    _g(r["design_deg"]),
                    _g(r["decentralised_deg"]),
                    _g(r["linear_deg"]),
                    _g(r["linear_decentralised_deg"]),
                    _g(r["ratio"], 3),
                    _g(r["design_roughness"], 3),
                    _g(r["decentralised_roughness"], 3),
                    _g(r["linear_roughness"], 3),
                ]
                for r in rows
                if r["experiment"] == exp
            ],
            f"Peak |q_j − q_j,r| over t ∈ [{lo:g}, {hi:g}] s; roughness rms(Δτ)/rms(τ). Decentralised: the same laws with M0 = the nominal M(0)'s "
            "diagonal (no coupling in τ or in the observers' feed)",
        )
        if sensor.kind != "ideal":
            sec.note(
                f"With the {sensor.describe()} the quantised loop is chaotic: each row is one realisation (the spec's sensor offset and seed), "
                "one sample of a spread; the sensor-robustness section gives medians over realisations of the encoders' offsets."
            )
        sections.append(sec)
    sec = Section("Experiment 3: robustness to the input gain (f·M0 in the law and the observers)", "gain-robustness")
    sec.table(
        ["f", *(f"joint {j} peak error [deg]" for j in range(design.J)), "stable (every joint's peak below its amplitude)"],
        [[f"{g['f']:g}", *(_g(p) for p in g["peaks_deg"]), verdict(g["stable"], "yes", "NO")] for g in gain],
        f"Experiment 1's run with M0 scaled by f ∈ {{{', '.join(f'{f:g}' for f in GAIN_FACTORS)}}} in the law and the observers; the arm keeps its true inertia",
    )
    sec.para(
        "Gain factors the lumped disturbance absorbs (the eigenvalues of M_true(q)⁻¹·M0(q) over the links' angles; 1 when M0 is exact, the single link's f of experiment 3): "
        + "; ".join(f"{ARM_LABELS[k]}: {lo_:.3g} to {hi_:.3g}" for k, (lo_, hi_) in study.gain_errors.items())
        + "."
    )
    sections.append(sec)
    figures: FigureJobs = {joint_figure_path(j): partial(joint_figure, study, design, j) for j in range(design.J)}
    panel = Section("Tracking error per joint", "joint-figures")
    for j in range(design.J):
        panel.figure(joint_figure_path(j), f"Joint {j}: q_{j} − q_{j},r in every experiment, for every variant of the tables above.")
    sections.append(panel)
    return sections, figures


def arm_discussion_section(study: Study, design: JointsDesign, rows: list[dict], gain: list[dict]) -> Section:
    """What the arm's runs show, from their numbers; the paper's are of a single link."""
    sec = Section("What the simulation reproduces, and what it does not", "discussion")
    sec.para(
        f"The paper measured a single link ({PAPER_KIND}); this spec is a {design.J}-joint arm coupled through M0 (eq. 20), so the paper's numbers are not compared."
    )
    for exp in study.runs["design"]:
        mine = [r for r in rows if r["experiment"] == exp]
        ratios = ", ".join(f"joint {r['joint']} {_g(r['ratio'], 3)}" for r in mine)
        worse = [r["joint"] for r in mine if not r["ratio"] < 1]
        sec.para(
            f"{exp}: the design's peak error over the linear baseline's is {ratios}"
            + (f"; the design does NOT beat the baseline at joint(s) {', '.join(map(str, worse))}." if worse else ": the design's is smaller at every joint.")
        )
        lost = [r["joint"] for r in mine if not r["decentralised_deg"] < float(design.spec.rig.joints[r["joint"]].reference.amplitude)]
        if lost:
            sec.para(
                f"{exp}: with M0 decentralised (the nominal M(0)'s diagonal) joint(s) {', '.join(map(str, lost))} leave the reference amplitude: the coupling of M0 matters."
            )
    lo, hi = study.gain_errors["design"]
    stable = [g["f"] for g in gain if g["stable"]]
    sec.para(
        f"With M0 as stated the lumped disturbance absorbs gain factors {lo:.3g} to {hi:.3g}; experiment 3 stays bounded for f = "
        + (", ".join(f"{f:g}" for f in stable) or "none")
        + " of "
        + ", ".join(f"{g['f']:g}" for g in gain)
        + f" (a {float(design.spec.rig.duration):g} s run: a slower divergence would count as bounded)."
    )
    sec.note(arm_kind(design).describe_rig(dataclasses.replace(design.spec.joints[0], rig=design.spec.rig)))
    return sec
