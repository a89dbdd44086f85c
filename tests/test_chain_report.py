"""``rftc build`` on examples/chain-n3m2.toml (n = 3, m = 2, no [rig]): the chain with its
defaults, the experiments that fit a generic plant, the finite-time claim, and words and
units from the plant kind (plain units, no degrees, no torque)."""

from __future__ import annotations

import json
import re
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from rftc import derive, load_spec
from rftc.cli import main

CHAIN_EXAMPLE = ROOT / "examples" / "chain-n3m2.toml"
EXPERIMENTS = {"offload", "offload_encoder16", "onload", "gain_f0.85", "gain_f0.9", "gain_f1", "gain_f5"}
METRIC_KEYS = {"stable", "diverged", "band_min", "band_max", "band_width", "rms_error", "max_abs_u", "roughness", "x_estimate_rms", "xi_estimate_rms", "xi_rms"}
FIGURES = {
    f"figures/{k}.png" for k in ("offload", "offload_encoder16", "onload", "gain_sweep_design", "gain_sweep_baseline", "finite_time", "sensor_robustness")
}


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("chain") / "out"
    assert main(["build", str(CHAIN_EXAMPLE), "-o", str(out), "--sensor-realisations", "2"]) == 0  # the sensor section in its words, cheaply
    return out


class _Images(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.src: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.src += [v for k, v in attrs if tag == "img" and k == "src"]


def test_the_example_has_no_rig_and_the_readme_names_it():
    assert "rig" not in tomllib.loads(CHAIN_EXAMPLE.read_text())
    assert "examples/chain-n3m2.toml" in (ROOT / "README.md").read_text()


@pytest.mark.slow
def test_experiments_and_metrics_of_a_generic_plant(built):
    doc = json.loads((built / "results.json").read_text())
    assert set(doc["experiments"]) == EXPERIMENTS
    assert doc["experiments"]["offload"]["amplitude"] == 0.5  # plain units: no _deg key
    for exp in doc["experiments"].values():
        assert set(exp["design"]) == METRIC_KEYS
    assert all(row["passed"] for row in doc["verification"])
    iv = doc["stable_gain_interval"]
    assert iv["design"]["low"] < 1 < iv["design"]["high"] and iv["baseline"]["low"] < 1 < iv["baseline"]["high"]


@pytest.mark.slow
def test_the_step_in_the_disturbance_is_what_the_loop_compensates(built):
    """Experiment 2 adds 1 to x^(3) on [2.5, 3.5) s. Once the loop has compensated it, x^(3)
    is as before, so psi_true*du = -1 and the lumped xi = (psi_true - psi0)*u + xi_poly + load
    rises by 1 - 0.25*0.8 = 0.8 (by hand, psi_true = 1.25*psi0, psi0 = 1)."""
    from rftc.verification.experiments import experiment_signals, paper_experiment, rig_plant, run_experiment
    from rftc.verification.studies.disturbance import lumped_disturbance

    design = derive(load_spec(CHAIN_EXAMPLE)).baseline()
    xi = {}
    for number in (1, 2):
        exp = paper_experiment(design.spec, number)
        traj = run_experiment(design, exp)
        xi[number] = lumped_disturbance(rig_plant(design.spec), experiment_signals(design.spec, exp), traj, design.spec.psi0)
    t = traj.t
    settled = (t >= 3.0) & (t < 3.5)
    assert np.mean(xi[2][settled] - xi[1][settled]) == pytest.approx(0.8, rel=0.02)
    assert np.abs(xi[2][t < 2.5] - xi[1][t < 2.5]).max() == 0  # nothing before the step
    assert "step in ξ of 1 on [2.5, 3.5) s" in (built / "report.md").read_text()


@pytest.mark.slow
def test_every_figure_is_written_and_referenced(built):
    parser = _Images()
    parser.feed((built / "report.html").read_text())
    assert set(parser.src) == FIGURES and all((built / f).is_file() for f in FIGURES)


@pytest.mark.slow
def test_words_and_units_come_from_the_chain(built):
    md = (built / "report.md").read_text()
    experiments = md.split("## Experiment 1", 1)[1]
    experiments = re.sub(r"phase margin [0-9.]+°", "", experiments)  # a phase is in degrees for every kind
    for word in ("°", "[deg]", "N·m", "torque", "M0", " rad", "angle", "μ̂", "revolution", "counts/rev"):
        assert word not in experiments, word
    assert "2^b counts per unit of output" in md and "Half a count, 0.5/2^b" in md
    assert "the controller with ψ0/f" in md and "The paper measured its design on a manipulator" in md


@pytest.mark.slow
def test_the_finite_time_claim_is_stated_from_its_numbers(built):
    doc = json.loads((built / "results.json").read_text())
    claim = doc["finite_time"]
    md = (built / "report.md").read_text()
    settle = claim["settle_s"]
    assert f"{settle['design_law_estimates']:.3g} s with the FTSO and {settle['baseline_law_estimates']:.3g} s with the GPIO" in md
    labels = [e["estimate"] for e in claim["estimates"]]
    assert labels == ["x^_0", "x^_1", "x^_2", "xi^_0", "xi^_1"]
    for e in claim["estimates"]:
        assert e["baseline_floor_factor"] == pytest.approx(2, rel=0.05)  # first-order Euler, nothing else
    said = re.search(r"lowers the FTSO's floor of x̂_0 by a factor ([0-9.]+)", md)
    assert said and float(said[1]) == pytest.approx(claim["estimates"][0]["design_floor_factor"], rel=1e-2)
