"""The main job works for every documented option (issue 27, item 2): ``rftc build`` of the
bundled example with each scheme, each scalar, each pow, a tunable bandwidth and an
innovation limit, and of the chain example with each scheme, exits 0 with every
verification check passed; the baseline's stable gain interval from the nonlinear
simulation agrees with python-control's linear prediction (a second method) within 10 %;
the derived design is the same for every option that only changes the C. A loop that
diverges is exit 1 with the report written. Before: every implicit-scheme build was exit 3
(LinAlgError in the linear prediction) and a diverging loop exit 3 with nothing written
(the sensor-robustness figure could not put "every run diverged" on a log axis).

The sensor-robustness runs are left out (``--sensor-realisations 0``) except where the
section is what is tested (the diverging loop)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w
from conftest import ROOT

RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]
PAPER, CHAIN = ROOT / "examples" / "paper-manipulator.toml", ROOT / "examples" / "chain-n3m2.toml"
#: measured when written: the simulated interval lies 5-7 % inside the linear prediction's
PREDICTION_TOLERANCE = 0.10


def _spec(tmp_path: Path, source: Path, **changes: dict) -> Path:
    doc = tomllib.loads(source.read_text())
    for table, values in changes.items():
        doc.setdefault(table, {}).update(values)
    path = tmp_path / source.name
    path.write_text(tomli_w.dumps(doc))
    return path


def _build(spec: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "RFTC_WORKERS": "2"}
    return subprocess.run([*RFTC, "build", str(spec), "-o", str(out), *extra], capture_output=True, text=True, timeout=1800, env=env)


def _check(out: Path, done: subprocess.CompletedProcess[str]) -> dict:
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    failed = [c for c in results["verification"] if not c["passed"] and not c["info"]]
    assert not failed, failed
    for name in ("report.html", "report.md"):
        assert (out / name).stat().st_size > 1000
    interval = results["stable_gain_interval"]
    simulated, predicted = interval["baseline"], interval["baseline_linear_prediction"]
    for end in ("low", "high"):
        assert abs(simulated[end] / predicted[end] - 1) < PREDICTION_TOLERANCE, (end, simulated, predicted)
    assert interval["design"]["low"] < 1 < interval["design"]["high"]
    return results


#: euler is the bundled example's own scheme: that build is the session's shared one
#: (conftest.example_build), checked the same way below, not a second build of the same spec
PAPER_OPTIONS = {
    "rk4": {"codegen": {"scheme": "rk4"}},
    "implicit": {"codegen": {"scheme": "implicit"}},
    "float": {"codegen": {"scalar": "float"}},
    "float-implicit": {"codegen": {"scalar": "float", "scheme": "implicit"}},
    "exp2log2": {"codegen": {"pow": "exp2log2"}},
    "tunable": {"codegen": {"tunable": ["observer.bandwidth"]}},
    "innovation-limit": {"observer": {"innovation_limit": "0.01"}},
}


@pytest.fixture(scope="module")
def paper_gains() -> dict:
    from rftc.designer.design import derive
    from rftc.designer.serialize import design_to_dict
    from rftc.designer.spec.model import load_spec

    d = design_to_dict(derive(load_spec(PAPER)))
    return {"controller": d["controller"]["gains"], "observer": d["observer"]["gains"]}


@pytest.mark.slow
@pytest.mark.parametrize("option", list(PAPER_OPTIONS))
def test_the_bundled_example_builds_with_every_option(tmp_path, option, paper_gains):
    spec = _spec(tmp_path, PAPER, **PAPER_OPTIONS[option])
    out = tmp_path / "out"
    results = _check(out, _build(spec, out, "--sensor-realisations", "0"))
    assert results["design"]["controller"]["gains"] == paper_gains["controller"]
    assert results["design"]["observer"]["gains"] == paper_gains["observer"]


@pytest.mark.slow
def test_the_bundled_example_builds_with_its_own_options(example_build, paper_gains):
    """The option ``codegen.scheme = "euler"`` is the example as it is: its one build (with
    the sensor-robustness runs, which change none of what is checked here), exit 0 asserted
    where it is made."""
    assert tomllib.loads(PAPER.read_text())["codegen"]["scheme"] == "euler"
    results = _check(example_build, subprocess.CompletedProcess([], 0, "", ""))
    assert results["design"]["controller"]["gains"] == paper_gains["controller"]
    assert results["design"]["observer"]["gains"] == paper_gains["observer"]


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["euler", "rk4", "implicit"])
def test_the_chain_example_builds_with_every_scheme(tmp_path, scheme):
    spec = _spec(tmp_path, CHAIN, codegen={"scheme": scheme})
    out = tmp_path / "out"
    _check(out, _build(spec, out, "--sensor-realisations", "0"))


@pytest.mark.slow
def test_the_period_study_runs_with_the_implicit_scheme(tmp_path):
    spec = _spec(tmp_path, PAPER, codegen={"scheme": "implicit"})
    out = tmp_path / "out"
    done = subprocess.run(
        [*RFTC, "report", str(spec), "-o", str(out), "--period-study", "--sensor-realisations", "0"], capture_output=True, text=True, timeout=1800
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "period" in (out / "report.md").read_text().lower()


@pytest.mark.slow
def test_a_diverging_loop_is_exit_1_with_the_report_written(tmp_path):
    spec = _spec(tmp_path, PAPER, rig={"inertia_ratio": "3"})
    out = tmp_path / "out"
    done = _build(spec, out, "--sensor-realisations", "2")
    assert done.returncode == 1, done.stderr[-2000:]
    assert "internal error" not in done.stderr
    results = json.loads((out / "results.json").read_text())
    assert any(not c["passed"] for c in results["verification"])
    assert (out / "report.html").is_file() and (out / "figures").is_dir()
    rows = results["sensor_robustness"]["rows"]
    # no run holds: with the default innovation limit (issue 27) the diverging loop restarts
    # from y instead of overflowing, so its runs stay finite but leave the reference's
    # amplitude (stable: finite and peak < amplitude), and the section counts none stable
    assert rows and all(r["design"]["stable_fraction"] == 0 for r in rows)
