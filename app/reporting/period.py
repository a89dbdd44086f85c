"""The report's sample-period study (``rftc build --period-study``): peak error and torque
roughness against Ts for every scheme, and the largest Ts at which each stays in the band.
Every sentence is computed from the runs of ``rftc.verification.studies.period``."""

from __future__ import annotations

from fractions import Fraction

from rftc.designer.design import Design
from rftc.reporting.document import Cell, Section
from rftc.verification.studies.period import VARIANTS, PeriodRun, PeriodStudy, run_period_study


def _ms(ts: Fraction | None) -> str:
    return "none" if ts is None else f"{float(ts) * 1e3:g} ms"


def _cell(run: PeriodRun, unit: str) -> Cell:
    if run.peak is None:
        return Cell(run.note or "diverged", "fail")
    text = f"{run.peak:.4g}{unit} / {run.roughness:.3g}"
    return Cell(text if run.in_band else f"{text} (out of band)", "" if run.in_band else "fail")


def period_section(design: Design, study: PeriodStudy | None = None) -> Section:
    """The section; runs the study when ``study`` is not given."""
    study = study if study is not None else run_period_study(design)
    exp = study.experiment
    ch, unit = exp.channel, exp.channel.inline
    labels = [label for label, _, _ in VARIANTS]
    periods = sorted({r.ts for r in study.runs})
    sec = Section("Sample-period study", "sample-period")
    sec.para(
        f"Experiment 1 ({float(exp.amplitude):g}{unit}, {float(exp.frequency):g} Hz, {float(exp.duration):g} s, ideal sensor) at "
        f"Ts = {', '.join(_ms(t) for t in periods)}, for the finite-time design with each observer scheme and for its linear "
        f"baseline; each cell is the generated C of that variant run in the loop ({len(study.runs)} runs, {study.seconds:.1f} s). "
        f"Cells: peak |{ch.symbol} − {ch.symbol}_r| over t ∈ [{exp.band_window[0]:g}, {exp.band_window[1]:g}] s and the input's roughness "
        f"rms(Δu)/rms(u); in the band means finite with |{ch.symbol} − {ch.symbol}_r| below the reference amplitude "
        f"({float(exp.amplitude):g}{unit}) over that window."
    )
    rows: list[list[object]] = [[_ms(ts), *(_cell(study.run(label, ts), unit) for label in labels)] for ts in periods]
    rows.append(["largest Ts in the band", *(_ms(study.largest_in_band(label)) for label in labels)])
    sec.table(["Ts", *labels], rows, "Peak error / roughness against the sample period")
    implicit, euler, base = "finite-time, implicit", "finite-time, euler", "baseline, euler"
    one_ms = Fraction(1, 1000)
    if one_ms in periods:
        at = {label: study.run(label, one_ms) for label in (implicit, euler, base)}
        if all(r.peak is not None for r in at.values()):
            sec.para(
                f"At Ts = 1 ms the finite-time design's peak error is {at[implicit].peak:.3g}{unit} with the implicit scheme against "
                f"{at[euler].peak:.3g}{unit} with forward Euler and {at[base].peak:.3g}{unit} for the baseline. The implicit scheme "
                f"stays in the band up to {_ms(study.largest_in_band(implicit))}, forward Euler up to {_ms(study.largest_in_band(euler))}, "
                f"the baseline with forward Euler up to {_ms(study.largest_in_band(base))}."
            )
    sec.note(
        "The implicit scheme is backward Euler taken in the current sample order: the step corrects the estimate with y_k "
        "before it computes u_k, so u_k depends on y_k directly (README, codegen.scheme). The explicit schemes compute u_k "
        "from the estimate of the previous sample."
    )
    return sec
