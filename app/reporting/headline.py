"""The report's headline: for each experiment, the design against its comparison in the
numbers a control engineer looks at first, and a one-line verdict naming what went wrong.

"Comparison" is the design the build compares with (today the linear GPIO/GPI baseline
of eq. 21 with the same poles, ``Comparison.baseline`` of the suite); the headline reads it
through :func:`comparison_run` only, so another comparison slots in there.

A finding is stated from the numbers alone, with the rule that made it:

- *chatter*: the design's input roughness rms(Δu)/rms(u) exceeds its comparison's by more
  than ``CHATTER_FACTOR`` (and is above ``ROUGHNESS_FLOOR``, below which both inputs are
  smooth whatever their ratio);
- *saturation*: a run's applied input reaches the spec's bound (controller.u_min/u_max);
- *loss*: the design does not stay bounded where its comparison does, or its error band
  is wider than its comparison's;
- *diverged*: a run left every bound (its numbers are meaningless and not shown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rftc.designer.joints import JointsDesign
from rftc.reporting.document import Cell, Section
from rftc.verification.experiments import arm_kind
from rftc.verification.harness.joints_cloop import ArmRun
from rftc.verification.plants.model import Channel
from rftc.verification.studies.suite import Comparison, Run, Study, Suite

#: the design's roughness over its comparison's above which the verdict says "chatter"
CHATTER_FACTOR = 10.0
#: a roughness below which an input counts as smooth whatever the ratio: a sample-to-sample
#: jitter of 5 % of the input's rms (the two-link arm's ideal-sensor runs, 0.023-0.047, are
#: 10-14x their baseline's and stay below it; the issue's third-order chatter is 0.89)
ROUGHNESS_FLOOR = 0.05
#: the fraction of the bound within which an applied input counts as at the bound
BOUND_TOLERANCE = 1e-9


@dataclass(frozen=True)
class RunFigures:
    """One run's headline numbers: output's in the display unit, the input's in its model unit."""

    diverged: bool
    stable: bool
    peak_error: float  # max |error| over the steady window
    startup_peak_error: float  # max |error| before the window (the start-up transient)
    band_width: float
    roughness: float
    max_abs_u: float
    at_bound: float  # fraction of the run's samples with the applied input at a bound (0 without bounds)

    def as_dict(self) -> dict[str, object]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class HeadlineRow:
    key: str
    experiment: str
    joint: int
    design: RunFigures
    comparison: RunFigures
    ratio: float | None  # the comparison's band width over the design's (> 1: the design's is narrower)
    findings: tuple[str, ...]  # "chatter", "saturation", "loss", "diverged"
    verdict: str
    warnings: tuple[str, ...]  # one sentence per finding, for the CLI

    def as_dict(self) -> dict[str, object]:
        return {
            "key": self.key,
            "experiment": self.experiment,
            "joint": self.joint,
            "design": self.design.as_dict(),
            "comparison": self.comparison.as_dict(),
            "band_width_ratio_comparison_over_design": self.ratio,
            "findings": list(self.findings),
            "verdict": self.verdict,
        }


def comparison_run(comp: Comparison) -> Run:
    """The run of the design the headline compares with (the one place that chooses it)."""
    return comp.baseline


def _at_bound(u: np.ndarray, bounds: tuple[float | None, float | None]) -> float:
    lo, hi = bounds
    if u.size == 0 or (lo is None and hi is None):
        return 0.0
    hit = np.zeros(u.shape, dtype=bool)
    if hi is not None:
        hit |= u >= hi - BOUND_TOLERANCE * max(1.0, abs(hi))
    if lo is not None:
        hit |= u <= lo + BOUND_TOLERANCE * max(1.0, abs(lo))
    return float(np.mean(hit))


def run_figures(run: Run, comp: Comparison, bounds: tuple[float | None, float | None]) -> RunFigures:
    m = run.metrics
    nan = math.nan
    t0, _ = comp.experiment.band_window
    traj = run.traj
    if m.diverged:
        return RunFigures(True, False, nan, nan, nan, nan, nan, _at_bound(np.nan_to_num(traj.u.ravel()), bounds))
    scale = comp.experiment.channel.scale
    before = traj.t < t0
    startup = float(np.max(np.abs(traj.error[before]))) * scale if np.any(before) else nan
    return RunFigures(
        False,
        m.stable,
        max(abs(m.band_min), abs(m.band_max)),
        startup,
        m.band_width,
        m.roughness,
        m.max_abs_u,
        _at_bound(traj.u.ravel(), bounds),
    )


def _g(value: float, digits: int = 3) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _judge(d: RunFigures, c: RunFigures, ratio: float | None, names: tuple[str, str], unit: str, inp: str) -> tuple[tuple[str, ...], str, tuple[str, ...]]:
    """The findings, the verdict line and one warning sentence per finding."""
    design, other = names
    findings: list[str] = []
    parts: list[str] = []
    warnings: list[str] = []
    if d.diverged or c.diverged:
        lost = [n for n, f in zip(names, (d, c)) if f.diverged]
        findings.append("diverged")
        parts.append(f"DIVERGED: {' and '.join(lost)}")
        warnings.append(f"{' and '.join(lost)} diverged")
    if d.diverged and not c.diverged:
        findings.append("loss")
    if not d.diverged and not d.stable:
        findings.append("loss")
        parts.append(f"LOSS: {design} left the reference amplitude" + ("" if not c.stable else f" where {other} stayed bounded"))
        warnings.append(f"{design} did not stay bounded" + (f" where {other} did" if c.stable else ""))
    if ratio is not None:
        if ratio < 1:
            findings.append("loss")
            parts.append(f"LOSS: {other}'s band is {1 / ratio:.3g}× narrower")
            warnings.append(f"{other}'s error band is {1 / ratio:.3g} times narrower than {design}'s")
        elif ratio > 1:
            parts.append(f"{design}'s band is {ratio:.3g}× narrower")
        else:
            parts.append("equal bands")
    if math.isfinite(d.roughness) and d.roughness > ROUGHNESS_FLOOR and (not math.isfinite(c.roughness) or d.roughness > CHATTER_FACTOR * c.roughness):
        findings.append("chatter")
        factor = d.roughness / c.roughness if math.isfinite(c.roughness) and c.roughness > 0 else math.inf
        parts.append(f"CHATTER: {inp} roughness {_g(d.roughness)} against {_g(c.roughness)} (×{_g(factor)} > ×{CHATTER_FACTOR:g})")
        warnings.append(
            f"{design}'s {inp} chatters: roughness rms(Δu)/rms(u) {_g(d.roughness)} against {other}'s {_g(c.roughness)}, "
            f"more than {CHATTER_FACTOR:g} times; max |u| {_g(d.max_abs_u)} against {_g(c.max_abs_u)}"
        )
    saturated = [(n, f) for n, f in zip(names, (d, c)) if f.at_bound > 0]
    if saturated:
        findings.append("saturation")
        said = ", ".join(f"{n} {100 * f.at_bound:.3g} % of samples" for n, f in saturated)
        parts.append(f"SATURATION: {inp} at its bound ({said})")
        warnings.append(f"the {inp} reaches its bound (controller.u_min/u_max): {said}")
    if not parts:
        parts.append("no band ratio (a run left the amplitude)")
    return tuple(dict.fromkeys(findings)), "; ".join(parts), tuple(warnings)


def _short(title: str) -> str:
    """``Experiment 1: offload (...), ideal sensor`` -> ``Experiment 1, ideal sensor``: the
    reference's words are in the experiment's own section."""
    head, _, rest = title.partition(":")
    tail = rest.rsplit("),", 1)[-1].strip() if ")," in rest else ""
    what = rest.split("(", 1)[0].strip()
    return ", ".join(p for p in (head.strip(), what, tail) if p)


def headline_rows(suite: Suite) -> list[HeadlineRow]:
    """One row per experiment of ``suite`` (experiment 3 at f = 1 is experiment 1's
    reference at its own amplitude; its sweep is summed up by :func:`sweep_line`)."""
    names = (suite.design.name, suite.baseline.name)
    ctrl = suite.design.spec.controller
    bounds = (None if ctrl.u_min is None else float(ctrl.u_min), None if ctrl.u_max is None else float(ctrl.u_max))
    unit = suite.kind.output.inline
    inp = suite.kind.input.quantity
    rows = []
    for comp in suite.comparisons:
        d = run_figures(comp.design, comp, bounds)
        c = run_figures(comparison_run(comp), comp, bounds)
        ratio = comp.band_ratio
        findings, verdict, warnings = _judge(d, c, ratio, names, unit, inp)
        rows.append(HeadlineRow(comp.key, _short(comp.title), 0, d, c, ratio, findings, verdict, warnings))
    return rows


DEG = 180 / math.pi
#: the arm study's variant the headline compares with (the linear baseline with the same M0)
ARM_COMPARISON = "linear"


def arm_run_figures(run: ArmRun, j: int, ts: float, window: tuple[float, float], amplitude_deg: float, bounds: tuple[float | None, float | None]) -> RunFigures:
    """:func:`run_figures` of joint ``j`` of an arm run (error in degrees, torque in N·m)."""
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


def arm_headline_rows(study: Study, design: JointsDesign) -> list[HeadlineRow]:
    """One row per experiment and joint of the arm's study, with the verdict rules of one joint."""
    names = (design.name, design.baseline().name)
    kind = arm_kind(design)
    ts = float(design.spec.ts)
    rows = []
    for exp, run in study.runs["design"].items():
        other = study.runs[ARM_COMPARISON][exp]
        for j in range(design.J):
            ctrl = design.joints[j].spec.controller
            bounds = (None if ctrl.u_min is None else float(ctrl.u_min), None if ctrl.u_max is None else float(ctrl.u_max))
            amplitude = float(design.spec.rig.joints[j].reference.amplitude)
            d = arm_run_figures(run, j, ts, study.window, amplitude, bounds)
            c = arm_run_figures(other, j, ts, study.window, amplitude, bounds)
            ratio = c.band_width / d.band_width if d.stable and c.stable and d.band_width > 0 else None
            findings, verdict, said = _judge(d, c, ratio, names, kind.output.inline, kind.input.quantity)
            rows.append(HeadlineRow(exp, exp, j, d, c, ratio, findings, verdict, tuple(f"joint {j}: {w}" for w in said)))
    return rows


def arm_sweep_line(study: Study, design: JointsDesign) -> str:
    """Experiment 3 of the arm in one sentence: the factors f (f·M0 in the law and the
    observers) at which every joint stayed below its amplitude."""
    ts = float(design.spec.ts)
    amplitudes = [float(jt.reference.amplitude) for jt in design.spec.rig.joints]
    kept, lost = [], []
    for f, run in study.gain.items():
        ok = all(arm_run_figures(run, j, ts, study.window, a, (None, None)).stable for j, a in enumerate(amplitudes))
        (kept if ok else lost).append(f"{f:g}")
    text = f"Experiment 3 (f·M0 in the law and the observers): every joint of {design.name} stays bounded for f = {', '.join(kept) or 'none'}"
    return text + (f"; not for f = {', '.join(lost)}." if lost else ".")


def sweep_line(suite: Suite) -> tuple[str, bool]:
    """Experiment 3 in one sentence: the f-interval each loop stays bounded in; and whether
    the design's is the narrower (a loss)."""
    sw = suite.sweep
    di, bi = sw.design_interval, sw.baseline_interval
    names = (suite.design.name, suite.baseline.name)
    text = f"Experiment 3 (input-gain factor f): {names[0]} stays bounded for f in {di.describe()}, {names[1]} for f in {bi.describe()}"
    loss = False
    if None not in (di.low, di.high, bi.low, bi.high):
        loss = di.high / di.low < bi.high / bi.low
        text += f"; {'LOSS: ' + names[1] if loss else names[0]} tolerates the wider range"
    return text + ".", loss


def _pair(d: float, c: float, digits: int = 3) -> str:
    return f"{_g(d, digits)} / {_g(c, digits)}"


def headline_section(suite: Suite, rows: list[HeadlineRow], *more: str | None) -> Section:
    """The headline table, the rules of its verdicts, experiment 3 in a sentence and ``more``
    sentences (the sensor robustness' finding)."""
    text, _ = sweep_line(suite)
    window = suite.comparisons[0].experiment.band_window
    return result_section((suite.design.name, suite.baseline.name), suite.kind.output, suite.kind.input, rows, window, False, text, *more)


def result_section(
    names: tuple[str, str], out: Channel, inp: Channel, rows: list[HeadlineRow], window: tuple[float, float], per_joint: bool, *more: str | None
) -> Section:
    """The headline of J >= 1 joints (a joint column when ``per_joint``), its rules and ``more`` sentences."""
    sec = Section(f"Result: {names[0]} against its comparison {names[1]}", "result")
    table_rows: list[list[object]] = []
    for row in rows:
        d, c = row.design, row.comparison
        css = "fail" if set(row.findings) & {"chatter", "saturation", "loss", "diverged"} else "pass"
        table_rows.append(
            [
                row.experiment,
                *([str(row.joint)] if per_joint else []),
                _pair(d.peak_error, c.peak_error),
                _pair(d.band_width, c.band_width),
                "–" if row.ratio is None else f"{row.ratio:.3g}",
                _pair(d.roughness, c.roughness),
                _pair(d.max_abs_u, c.max_abs_u),
                Cell(row.verdict, css),
            ]
        )
    lo, hi = window
    sec.table(
        [
            *(["experiment", "joint"] if per_joint else ["experiment"]),
            out.label(f"peak |error| {names[0]} / {names[1]}"),
            out.label("error band width"),
            "band ratio (comparison / design)",
            f"{inp.quantity} roughness rms(Δu)/rms(u)",
            inp.label("max |u|"),
            "verdict",
        ],
        table_rows,
    )
    sec.para(
        # the arm's per-joint figures draw the whole run, the single joint's the transient apart
        f"Steady part t ∈ [{lo:g}, {hi:g}] s"
        + (
            " (each joint's figure draws the whole run, the start-up transient included). "
            if per_joint
            else " (the start-up transient is drawn apart in each experiment's figure). "
        )
        + f"Chatter: the design's roughness above {CHATTER_FACTOR:g}× its comparison's and above {ROUGHNESS_FLOOR:g}; "
        "saturation: the applied input at controller.u_min/u_max; loss: the comparison's band narrower, or the design unbounded where the comparison is not.",
    )
    for line in more:
        if line:
            sec.para(line)
    return sec


def warnings_of(suite: Suite, rows: list[HeadlineRow]) -> list[str]:
    """The CLI's warnings: one line per finding of chatter, saturation, loss or divergence."""
    out = [f"{row.experiment}: {w}" for row in rows for w in row.warnings]
    text, loss = sweep_line(suite)
    if loss:
        out.append(text)
    return out
