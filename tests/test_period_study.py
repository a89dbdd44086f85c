"""The sample-period study (verification/studies/period.py) and its report section."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import pytest
from conftest import EXAMPLE

from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.reporting.period import period_section
from rftc.verification.experiments import paper_experiment
from rftc.verification.studies.c_experiment import run_c_experiment
from rftc.verification.studies.metrics import run_metrics
from rftc.verification.studies.period import VARIANTS, PeriodRun, PeriodStudy, run_period_study, variant_design

MS = Fraction(1, 1000)


@pytest.fixture(scope="module")
def design():
    return derive(load_spec(EXAMPLE))


@pytest.fixture(scope="module")
def study(design):
    return run_period_study(design, periods=(MS / 10, MS))


def test_largest_in_band_is_the_end_of_the_first_run_in_band(design):
    runs = [PeriodRun("a", ts, 1.0, 0.1, ok) for ts, ok in ((MS, True), (2 * MS, True), (3 * MS, False), (5 * MS, True))]
    runs += [PeriodRun("b", ts, None, None, False, "diverged") for ts in (MS, 2 * MS, 3 * MS, 5 * MS)]
    s = PeriodStudy(tuple(runs), paper_experiment(design.spec, 1), 0.0)
    assert s.largest_in_band("a") == 2 * MS  # 5 ms is in the band again, but past a gap
    assert s.largest_in_band("b") is None


@pytest.mark.slow
def test_every_variant_at_every_period_and_the_runs_are_the_ordinary_c_loop(study, design, tmp_path):
    assert {(r.variant, r.ts) for r in study.runs} == {(label, ts) for label, _, _ in VARIANTS for ts in (MS / 10, MS)}
    # the study's own build (controller and driver as one unit, the plant compiled once)
    # gives exactly what the ordinary C-in-the-loop path gives for the same variant
    variant = variant_design(design, "implicit", False, MS)
    from rftc.designer.codegen import generate_files

    for name, text in generate_files(variant).items():
        (tmp_path / name).write_text(text)
    exp = paper_experiment(variant.spec, 1)
    m = run_metrics(run_c_experiment(variant, tmp_path, exp), exp.band_window, exp.amplitude_model, exp.channel)
    run = study.run("finite-time, implicit", MS)
    assert run.peak == max(abs(m.band_min), abs(m.band_max)) and run.roughness == m.roughness and run.in_band


def test_the_goals_of_the_implicit_scheme_at_one_millisecond(study):
    # issue 11: at Ts = 1 ms the implicit design's peak error <= 0.025°, where forward Euler
    # is no better than the linear baseline (~0.06°)
    implicit, euler = study.run("finite-time, implicit", MS), study.run("finite-time, euler", MS)
    assert implicit.peak is not None and euler.peak is not None
    assert implicit.peak <= 0.025 < euler.peak


def test_the_section_states_the_measured_numbers(study, design):
    sec = period_section(design, study)
    [table] = [b for b in sec.blocks if b.kind == "table"]
    assert table.headers == ["Ts", *(label for label, _, _ in VARIANTS)]
    assert [row[0].text for row in table.rows] == ["0.1 ms", "1 ms", "largest Ts in the band"]
    implicit = study.run("finite-time, implicit", MS)
    assert table.rows[1][3].text == f"{implicit.peak:.4g}° / {implicit.roughness:.3g}"
    text = " ".join(b.text for b in sec.blocks)
    assert f"{implicit.peak:.3g}° with the implicit scheme" in text and "u_k depends on y_k directly" in text


def test_a_variant_that_cannot_be_generated_is_reported_not_raised(design, monkeypatch):
    import rftc.verification.studies.period as ps
    from rftc.designer.errors import SpecError

    def refuse(*args, **kwargs):
        raise SpecError("codegen.scheme", "cannot", "implicit")

    monkeypatch.setattr(ps, "variant_design", refuse)
    s = run_period_study(dataclasses.replace(design), periods=(MS,), jobs=1)
    assert all(r.peak is None and not r.in_band and r.note.startswith("not generated") for r in s.runs)
