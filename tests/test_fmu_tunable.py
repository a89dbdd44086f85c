"""The FMU's codegen.tunable parameters are FMI tunable parameters, and its variables carry
units: a bandwidth set through fmi2SetReal gives the steps an FMU generated at that
bandwidth gives (a second FMU, its gains exact at generation), and a value outside the
certified set is refused with the gains kept."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from conftest import ROOT
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from rftc.cli import main

CHAIN = (ROOT / "examples" / "chain-n3m2.toml").read_text()


def _fmu(tmp_path, name: str, observer_bandwidth: int, tunable: bool) -> str:
    text = CHAIN.replace("poles = { bandwidth = 40 }", f"poles = {{ bandwidth = {observer_bandwidth} }}")
    if tunable:
        text += '\n[codegen]\ntunable = ["observer.bandwidth"]\n'
    spec = tmp_path / f"{name}.toml"
    spec.write_text(text)
    assert main(["generate", str(spec), "--target", "fmu", "-o", str(tmp_path / name)]) == 0
    return str(tmp_path / name / "chain.fmu")


def _steps(path: str, set_bandwidth: float | None, steps: int = 400) -> np.ndarray:
    md = read_model_description(path, validate=True)
    v = {x.name: x for x in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    if set_bandwidth is not None:
        fmu.setReal([v["observer_bandwidth"].valueReference], [set_bandwidth])
    ts = float(v["Ts"].start)
    out = []
    for k in range(steps):
        fmu.setReal([v["y"].valueReference, v["r"].valueReference], [0.5 * np.sin(2 * np.pi * k * ts), 0.4])
        fmu.doStep(k * ts, ts)
        out.append(fmu.getReal([v["u"].valueReference])[0])
    fmu.terminate()
    fmu.freeInstance()
    return np.array(out)


def test_a_tuned_bandwidth_steps_as_the_fmu_generated_at_it(tmp_path):
    tuned = _steps(_fmu(tmp_path, "tunable", 40, True), 50.0)
    direct = _steps(_fmu(tmp_path, "direct", 50, False), None)
    untuned = _steps(_fmu(tmp_path, "direct40", 40, False), None)
    assert np.max(np.abs(tuned - direct)) <= 1e-9 * np.max(np.abs(direct))
    assert np.max(np.abs(tuned - untuned)) > 1e-3 * np.max(np.abs(untuned))  # the setting did change the steps


def test_the_bandwidth_is_tunable_with_a_unit_and_refuses_a_negative_value(tmp_path):
    path = _fmu(tmp_path, "tunable", 40, True)
    md = read_model_description(path, validate=True)
    v = {x.name: x for x in md.modelVariables}
    assert (v["observer_bandwidth"].causality, v["observer_bandwidth"].variability) == ("parameter", "tunable")
    assert v["observer_bandwidth"].unit == "rad/s" and v["Ts"].unit == "s"
    assert '<Unit name="s">' in zipfile.ZipFile(path).read("modelDescription.xml").decode()
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = v["observer_bandwidth"].valueReference
    with pytest.raises(FMICallException):
        fmu.setReal([vr], [-1.0])
    assert fmu.getReal([vr]) == [40.0]
    fmu.freeInstance()


def test_the_gains_follow_a_tuned_bandwidth(tmp_path):
    # issue 25's leftover: l_k were fixed parameters holding the generated values, stale
    # once observer_bandwidth was set. Now calculated parameters read from the state: after
    # fmi2SetReal(observer_bandwidth = 50) they are the gains the FMU generated at 50 states
    tuned, direct = _fmu(tmp_path, "tunable", 40, True), _fmu(tmp_path, "direct", 50, False)
    md = read_model_description(tuned, validate=True)
    v = {x.name: x for x in md.modelVariables}
    ells = [name for name in v if name.startswith("l_")]
    assert ells and all(v[name].causality == "calculatedParameter" and v[name].variability == "tunable" for name in ells)
    assert all(v[name].causality == "parameter" and v[name].variability == "fixed" for name in v if name.startswith("c_"))
    fixed_md = read_model_description(direct, validate=True)
    want = {x.name: float(x.start) for x in fixed_md.modelVariables if x.name.startswith("l_")}
    start = {x.name: float(x.start) for x in read_model_description(_fmu(tmp_path, "direct40", 40, False)).modelVariables if x.name.startswith("l_")}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(tuned), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="g")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = [v[name].valueReference for name in ells]
    assert fmu.getReal(refs) == pytest.approx([start[name] for name in ells], rel=1e-15)
    fmu.setReal([v["observer_bandwidth"].valueReference], [50.0])
    assert fmu.getReal(refs) == pytest.approx([want[name] for name in ells], rel=1e-15)
    with pytest.raises(FMICallException):
        fmu.setReal([refs[0]], [1.0])  # a calculated parameter is not set
    fmu.terminate()
    fmu.freeInstance()
    # the InitialUnknowns list the calculated gains, depending on the bandwidth alone
    index = {x.name: i for i, x in enumerate(md.modelVariables, 1)}
    unknowns = {u.variable.name: u for u in md.initialUnknowns}
    assert all(name in unknowns and [d.name for d in unknowns[name].dependencies] == ["observer_bandwidth"] for name in ells)
    assert index["observer_bandwidth"] > index[ells[-1]]
