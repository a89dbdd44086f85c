"""A build keeps its traces (traces.parquet) and opens with the headline; the Python API
takes a path, a TOML string or a dict and hands back DataFrames and python-control systems.

One build of the chain example (no sensor-robustness section) serves every test here. The
checks recompute what the report states from the traces (a second method: pandas on the
samples against the verification's metrics), never read a number back.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT

import rftc

pytestmark = pytest.mark.slow  # a whole build behind the fixture

CHAIN = ROOT / "examples" / "chain-n3m2.toml"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("chain")
    doc = tomllib.loads(CHAIN.read_text())  # a dict: what rftc.certified_design(dict) refused before
    folder = rftc.build(doc, out, sensor_realisations=0)
    return folder


def test_the_build_returns_its_folder_and_exit_code(built):
    assert built.exit_code == 0 and (built.path / "report.html").exists() and (built.path / "c").is_dir()


def test_every_reported_run_is_in_the_traces_for_design_and_comparison(built):
    runs = pd.read_parquet(built.path / "traces.parquet")
    results = json.loads((built.path / "results.json").read_text())
    assert set(runs.experiment.unique()) == set(results["experiments"])
    assert set(runs.role.unique()) == {"design", "comparison"}
    for column in ("t", "r", "output", "y", "x0", "x2", "xhat0", "xhat3", "u", "joint"):
        assert column in runs.columns, column
    sizes = runs.groupby(["experiment", "role"]).size()
    assert (sizes.xs("design", level="role") == sizes.xs("comparison", level="role")).all()  # the same samples for both


def test_the_band_recomputed_from_the_traces_is_the_reports(built):
    runs = pd.read_parquet(built.path / "traces.parquet")
    results = json.loads((built.path / "results.json").read_text())
    for key in ("offload", "offload_encoder16", "gain_f1"):
        for role, side in (("design", "design"), ("comparison", "baseline")):
            run = runs[(runs.experiment == key) & (runs.role == role)]
            steady = run[(run.t >= 2.0) & (run.t <= 4.0)]  # the chain's 4 s run: window [2, 4] s
            error = steady.output - steady.r
            width = float(error.max() - error.min())
            assert width == pytest.approx(results["experiments"][key][side]["band_width"], rel=1e-9), (key, role)
            du = np.diff(steady.u.to_numpy())
            roughness = np.sqrt(np.mean(du**2)) / np.sqrt(np.mean(steady.u.to_numpy() ** 2))
            assert roughness == pytest.approx(results["experiments"][key][side]["roughness"], rel=1e-9), (key, role)


def test_the_report_opens_with_the_headline_before_anything_else(built):
    html = (built.path / "report.html").read_text()
    assert html.index('id="result"') < html.index("<nav>") < html.index('id="spec"')
    assert html.index('id="verification"') > html.index('id="offload"')  # how it was checked comes after what it gave
    results = json.loads((built.path / "results.json").read_text())
    rows = {row["key"]: row for row in results["headline"]}
    assert set(rows) == {"offload", "offload_encoder16", "onload"}
    for key, row in rows.items():
        exp = results["experiments"][key]
        assert row["design"]["roughness"] == exp["design"]["roughness"]
        assert row["comparison"]["max_abs_u"] == exp["baseline"]["max_abs_u"]
    # the chain's encoder run chatters (0.63 against 0.0034 measured): the headline says so
    assert "chatter" in rows["offload_encoder16"]["findings"]
    assert "CHATTER" in html


def test_a_toml_string_a_path_and_a_dict_are_the_same_design():
    text = CHAIN.read_text()
    by_path, by_text, by_dict = rftc.certified_design(CHAIN), rftc.certified_design(text), rftc.certified_design(tomllib.loads(text))
    assert by_path.c == by_text.c == by_dict.c and by_path.ell == by_dict.ell


def test_a_spec_of_another_type_is_a_type_error():
    with pytest.raises(TypeError, match="path, a TOML string or a dict"):
        rftc.certified_design(42)


def test_simulate_gives_the_builds_run(built):
    frame = rftc.simulate(CHAIN, 1)
    results = json.loads((built.path / "results.json").read_text())
    for role, side in (("design", "design"), ("comparison", "baseline")):
        run = frame[frame.role == role]
        steady = run[(run.t >= 2.0) & (run.t <= 4.0)]
        width = float((steady.output - steady.r).max() - (steady.output - steady.r).min())
        assert width == pytest.approx(results["experiments"]["offload"][side]["band_width"], rel=1e-9)
    ds = rftc.simulate(CHAIN, 1, as_xarray=True)
    assert set(ds.sizes) == {"role", "t"} and ds.sizes["role"] == 2


def test_the_baseline_and_the_loop_are_python_control_systems(built):
    import control

    design = rftc.certified_design(CHAIN)
    gpic = rftc.linear_baseline(design)
    assert isinstance(gpic, control.StateSpace) and gpic.dt == float(design.spec.ts) and gpic.nstates == design.N
    loop = rftc.linearised_loop(design)
    results = json.loads((built.path / "results.json").read_text())
    predicted = results["stable_gain_interval"]["baseline_linear_prediction"]
    # the report's linear prediction contains f = 1 exactly when the loop's poles lie in the unit circle
    assert (predicted["low"] < 1 < predicted["high"]) == bool(np.max(np.abs(loop.poles())) < 1)


def test_a_design_shows_its_gains_and_formulas_in_jupyter():
    html = rftc.certified_design(ROOT / "examples" / "paper-manipulator.toml")._repr_html_()
    assert "3600" in html and "7/13" in html  # c_1 and rho_1 of the paper's design (its doctest)
    assert "<math>" in html  # the bandwidth formulas, as MathML


def test_a_sweep_run_keeps_its_series_and_its_row_is_the_series_band(tmp_path):
    from rftc.designer.spec.model import load_spec
    from rftc.reporting.traces import write_sweep_traces
    from rftc.verification.studies.sweep_runs import TRACE, Point, compile_point, run_batch

    point = Point(load_spec(CHAIN), traces=True)
    rows = [{"point": 0, **row} for row in run_batch(point, compile_point(point), [0, 1], 0)]
    assert all(TRACE in row for row in rows)
    write_sweep_traces(tmp_path, rows)
    assert not any(TRACE in row for row in rows)  # the row goes on to runs.csv without it
    runs = pd.read_parquet(tmp_path / "traces")  # the one line: every run of the folder
    for row in rows:
        run = runs[runs.realisation == row["realisation"]]
        steady = run[(run.t >= 2.0) & (run.t <= 4.0)]
        error = steady.output - steady.r
        assert float(error.max() - error.min()) == pytest.approx(row["band_width"], rel=1e-9)


def test_sweep_and_tune_hand_the_cli_options_it_parses(monkeypatch, tmp_path):
    """The wrappers' argv is what the commands' own parsers accept, with the values given
    (the commands are not run here: their runs are tested with the commands)."""
    from rftc import api
    from rftc.cli import build_parser

    seen = []

    def parse_only(name, argv):
        seen.append(build_parser().parse_args([name, *argv]))
        return 0

    monkeypatch.setattr(api, "_command", parse_only)
    (tmp_path / "runs.csv").write_text("point,stable\n0,True\n")
    rftc.sweep(CHAIN, tmp_path, ["rig.sensor.bits=12,14"], set=["rig.sensor.kind=encoder"], realisations=3, resume=True)
    rftc.tune(CHAIN, tmp_path, "encoder:14", budget=12, max_roughness=0.1, extra=["--gain-interval", "0.9:1.1"])
    sweep, tune = seen
    assert (sweep.vary, sweep.set, sweep.realisations, sweep.resume, sweep.output) == (
        ["rig.sensor.bits=12,14"],
        ["rig.sensor.kind=encoder"],
        3,
        True,
        str(tmp_path),
    )
    assert (tune.sensor, tune.budget, tune.max_roughness, tune.gain_interval) == ("encoder:14", 12, 0.1, "0.9:1.1")


def test_rftc_sweep_and_tune_stay_the_api_once_the_engine_and_tuner_are_imported(monkeypatch):
    import rftc.sweeps.engine
    import rftc.tuning.search
    from rftc import api

    calls = []
    monkeypatch.setattr(api, "sweep", lambda *a, **k: calls.append(("sweep", a)) or "table")
    monkeypatch.setattr(api, "tune", lambda *a, **k: calls.append(("tune", a)) or "folder")
    assert rftc.sweep("s.toml", "out", ["k=1"]) == "table" and rftc.tune("s.toml", "out", "encoder:12") == "folder"
    assert calls == [("sweep", ("s.toml", "out", ["k=1"])), ("tune", ("s.toml", "out", "encoder:12"))]
    assert callable(rftc.sweeps.engine.dask_client)  # the engine's module, beside the API's function
