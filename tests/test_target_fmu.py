"""rftc generate --target fmu: FMPy validates the FMU and, simulating it, gets the C's numbers.

The reference is the generated C99 controller compiled and called through the tests'
own harness (tests/c_harness.py): one NAME_step per sample, on the same inputs.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy  # a test dependency ('.[test]'): missing, these tests fail rather than skip
import numpy as np
import pytest
from c_harness import STRICT, build_shared, run
from conftest import EXAMPLE
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from recorded import nominal_loop, with_faults

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.pipeline import generate

SAMPLES = 1500
FMPY_HEADERS = Path(fmpy.__file__).parent / "c-code"


def _design(scalar: str = "double"):
    spec = load_spec(EXAMPLE)
    return derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    design = _design()
    ctrl = build_shared(design, tmp_path_factory.mktemp("recorder"))
    return with_faults(*nominal_loop(ctrl, float(design.spec.psi0), float(design.spec.ts), SAMPLES))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """{scalar: path of NAME.fmu} for the paper's design, written by the CLI."""
    out = {}
    for scalar in ("double", "float"):
        folder = tmp_path_factory.mktemp(f"fmu_{scalar}")
        assert main(["generate", str(EXAMPLE), "-o", str(folder), "--target", "fmu", "--scalar", scalar]) == 0
        out[scalar] = folder / "paper.fmu"
    return out


def _reference(design, y, r, folder: Path, hold: int = 1):
    """u, x̂ and fault after each sample from the C, each input row held for ``hold`` samples."""
    ctrl = build_shared(design, folder)
    dtype = np.float32 if design.spec.codegen.scalar == "float" else np.float64
    state = ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(state, float(dtype(y[0])))
    u, xhat, fault, faults = [], [], [], []
    for k in range(y.size):
        for _ in range(hold):
            ctrl.step(state, float(y[k]), list(r[k]))
            u.append(state.u)
            xhat.append(list(state.xhat))
            fault.append(state.fault)
            faults.append(state.faults)
    return np.array(u), np.array(xhat), np.array(fault), np.array(faults)


def _signals(ts: float, y: np.ndarray, r: np.ndarray, every: int = 1) -> np.ndarray:
    names = ["y", "r", *(f"r_d{i}" for i in range(1, r.shape[1]))]
    t = np.arange(y.size) * (ts * every)
    return np.array(list(zip(t, y, *r.T)), dtype=[("time", float), *((n, float) for n in names)])


@pytest.mark.slow
def test_cli_writes_one_fmu_with_sources_and_a_linux64_binary(fmus, tmp_path):
    path = fmus["double"]
    assert sorted(p.name for p in path.parent.iterdir()) == ["paper.fmu"]
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    assert names[0] == "modelDescription.xml"
    assert sorted(names) == ["binaries/linux64/paper.so", "modelDescription.xml", "sources/paper.c", "sources/paper.h", "sources/paper_fmi2.c"]
    # generating again over its own FMU needs no --force; a foreign file there does
    assert main(["generate", str(EXAMPLE), "-o", str(path.parent), "--target", "fmu"]) == 0
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "paper.fmu").write_bytes(b"PK not ours")
    assert main(["generate", str(EXAMPLE), "-o", str(foreign), "--target", "fmu"]) == 2


def test_the_sources_are_the_c99_controller(fmus):
    c99 = generate_files(_design())
    with zipfile.ZipFile(fmus["double"]) as archive:
        assert archive.read("sources/paper.c").decode() == c99["paper.c"]
        assert archive.read("sources/paper.h").decode() == c99["paper.h"]


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_fmpy_validate_finds_no_problem(fmus, scalar):
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmus[scalar])], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == "No problems found.", proc.stdout + proc.stderr
    assert validate_fmu(str(fmus[scalar])) == []


def test_model_description_declares_the_design(fmus):
    design = _design()
    md = fmpy.read_model_description(str(fmus["double"]))
    by_name = {v.name: v for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert inputs == ["y", "r", "r_d1", "r_d2"]
    assert outputs == ["u", "x_hat_0", "x_hat_1", "xi_hat_0", "xi_hat_1", "xi_hat_2", "fault", "faults"]
    # the gains and powers as fixed parameters, with the design's values (from the exact Fractions)
    for name, value in [("Ts", design.spec.ts), ("psi0", design.spec.psi0), ("iota", design.spec.observer.iota)]:
        assert float(by_name[name].start) == float(value)
    for prefix, values in (("c", design.c), ("rho", design.rho), ("l", design.ell)):
        for i, value in enumerate(values, 1):
            v = by_name[f"{prefix}_{i}"]
            assert (v.causality, v.variability) == ("parameter", "fixed") and float(v.start) == float(value)
    assert float(md.defaultExperiment.stepSize) == float(design.spec.ts)
    assert md.coSimulation.modelIdentifier == "paper" and md.guid.startswith("{")


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_simulate_fmu_reproduces_the_c_step_exactly(fmus, recorded, tmp_path, scalar):
    y, r = recorded
    design = _design(scalar)
    ts = float(design.spec.ts)
    u, xhat, fault, faults = _reference(design, y, r, tmp_path)
    outputs = ["u", "x_hat_0", "x_hat_1", "xi_hat_0", "xi_hat_1", "xi_hat_2", "fault", "faults"]
    res = fmpy.simulate_fmu(
        str(fmus[scalar]), start_time=0, stop_time=SAMPLES * ts, output_interval=ts, input=_signals(ts, y, r), output=outputs, validate=True
    )
    # row 0 is the state after initialization; row k + 1 the state after sample k
    assert res.size == SAMPLES + 1 and np.array_equal(res["time"][1:], (np.arange(SAMPLES) + 1) * ts)
    assert res["u"][0] == 0 and res["x_hat_0"][0] == float(np.float32(y[0]) if scalar == "float" else y[0])
    assert np.array_equal(res["u"][1:], u)
    for j, name in enumerate(outputs[1:6]):
        assert np.array_equal(res[name][1:], xhat[:, j]), name
    assert np.array_equal(res["fault"][1:], fault) and np.array_equal(res["faults"][1:], faults) and faults[-1] == 3


def test_a_longer_communication_step_takes_every_sample_in_it(fmus, recorded, tmp_path):
    y, r = recorded
    design = _design()
    ts, every, rows = float(design.spec.ts), 3, 200
    u, xhat, *_ = _reference(design, y[:rows], r[:rows], tmp_path, hold=every)
    res = fmpy.simulate_fmu(
        str(fmus["double"]), stop_time=rows * every * ts, output_interval=every * ts, input=_signals(ts, y[:rows], r[:rows], every), output=["u", "x_hat_0"]
    )
    assert res.size == rows + 1
    assert np.array_equal(res["u"][1:], u[every - 1 :: every]) and np.array_equal(res["x_hat_0"][1:], xhat[every - 1 :: every, 0])


@pytest.mark.slow
def test_fmpy_compile_rebuilds_the_binary_from_the_sources(fmus, recorded, tmp_path):
    if shutil.which("cmake") is None:
        pytest.fail("cmake is required by fmpy compile")
    y, r = recorded
    copy = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(fmus["double"]) as src, zipfile.ZipFile(copy, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):  # sources only: fmpy must build it
                dst.writestr(item, src.read(item))
    proc = subprocess.run([sys.executable, "-m", "fmpy", "compile", str(copy)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with zipfile.ZipFile(copy) as archive:
        assert "binaries/linux64/paper.so" in archive.namelist()
    ts, rows = float(_design().spec.ts), 300
    u, *_ = _reference(_design(), y[:rows], r[:rows], tmp_path / "ref")
    res = fmpy.simulate_fmu(str(copy), stop_time=rows * ts, output_interval=ts, input=_signals(ts, y[:rows], r[:rows]), output=["u"])
    assert np.array_equal(res["u"][1:], u)


def _official_functions() -> list[str]:
    """Every fmi2 function the Modelica Association's fmi2Functions.h declares (FMPy's copy)."""
    text = (FMPY_HEADERS / "fmi2Functions.h").read_text()
    return re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", text)


def test_every_fmi2_function_is_exported(fmus, tmp_path):
    names = _official_functions()
    assert len(names) == 44  # 25 common, 10 Model Exchange, 9 Co-Simulation (FMI 2.0.1)
    with zipfile.ZipFile(fmus["double"]) as archive:
        archive.extractall(tmp_path)
    lib = ctypes.CDLL(str(tmp_path / "binaries/linux64/paper.so"))
    assert [n for n in names if not hasattr(lib, n)] == []


@pytest.mark.slow
@pytest.mark.parametrize("headers", ["own", "official"])
def test_the_wrapper_compiles_strictly_against_either_header(tmp_path, headers):
    files = generate_files(_design(), "fmu")
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    # with the official header each definition is checked against its prototype
    extra = ["-DRFTC_FMI2_OFFICIAL_HEADERS", f"-I{FMPY_HEADERS}"] if headers == "official" else []
    compilers = ["gcc"] + (["clang"] if shutil.which("clang") else [])
    for cc in compilers:
        run([cc, *STRICT, "-fPIC", "-shared", *extra, "-Isources", "sources/paper.c", "sources/paper_fmi2.c", "-o", f"{cc}.so", "-lm"], cwd=tmp_path)


@pytest.fixture
def slave(fmus, tmp_path):
    """An instantiated, initialised FMU2Slave of the double FMU; freed afterwards."""
    folder = tmp_path / "unzipped"
    with zipfile.ZipFile(fmus["double"]) as archive:
        archive.extractall(folder)
    md = fmpy.read_model_description(str(folder))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier="paper", instanceName="t")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    yield fmu, vr, md
    fmu.terminate()
    fmu.freeInstance()


def test_unsupported_functions_return_fmi2error(slave):
    fmu, *_ = slave
    # a plain int would go through ctypes as a C int: pass the pointer as a pointer
    c, d, null = ctypes.c_void_p(fmu.component), fmu.dll, None
    calls = {
        "fmi2GetDirectionalDerivative": (c, null, 0, null, 0, null, null),
        "fmi2SetRealInputDerivatives": (c, null, 0, null, null),
        "fmi2GetRealOutputDerivatives": (c, null, 0, null, null),
        "fmi2CancelStep": (c,),
        "fmi2EnterEventMode": (c,),
        "fmi2NewDiscreteStates": (c, null),
        "fmi2EnterContinuousTimeMode": (c,),
        "fmi2CompletedIntegratorStep": (c, 0, null, null),
        "fmi2SetTime": (c, ctypes.c_double(0.0)),
        "fmi2SetContinuousStates": (c, null, 0),
        "fmi2GetDerivatives": (c, null, 0),
        "fmi2GetEventIndicators": (c, null, 0),
        "fmi2GetContinuousStates": (c, null, 0),
        "fmi2GetNominalsOfContinuousStates": (c, null, 0),
    }
    calls.update({f"fmi2Get{kind}Status": (c, 0, null) for kind in ("", "Real", "Integer", "Boolean", "String")})
    fmi2_error = 3
    for name, args in calls.items():
        assert getattr(d, name)(*args) == fmi2_error, name


def test_fixed_parameters_read_back_and_refuse_a_new_value(slave):
    fmu, vr, md = slave
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert fmu.getReal([vr[n] for n in start]) == list(start.values())
    fmu.setReal([vr["c_1"]], [start["c_1"]])  # the compiled value itself is accepted
    with pytest.raises(FMICallException):
        fmu.setReal([vr["c_1"]], [start["c_1"] * 2])
    with pytest.raises(FMICallException):
        fmu.setReal([vr["u"]], [1.0])  # an output


def test_a_wrong_guid_is_refused(fmus, tmp_path):
    with zipfile.ZipFile(fmus["double"]) as archive:
        archive.extractall(tmp_path)
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(tmp_path), modelIdentifier="paper")
    with pytest.raises(Exception, match="(?i)instantiat"):
        fmu.instantiate()


def test_a_saved_state_replays_the_same_samples(slave, recorded):
    fmu, vr, _ = slave
    y, r = recorded
    ts = float(_design().spec.ts)
    inputs, outputs = [vr[n] for n in ("y", "r", "r_d1", "r_d2")], [vr["u"], vr["x_hat_0"], vr["xi_hat_0"]]

    def advance(k0: int, count: int) -> list[list[float]]:
        seen = []
        for k in range(k0, k0 + count):
            fmu.setReal(inputs, [y[k], *r[k]])
            fmu.doStep(k * ts, ts)
            seen.append(fmu.getReal(outputs))
        return seen

    advance(0, 100)
    saved = fmu.getFMUstate()
    first = advance(100, 100)
    fmu.setFMUstate(saved)
    assert advance(100, 100) == first
    blob = fmu.serializeFMUstate(saved)
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    assert advance(100, 100) == first
    fmu.freeFMUstate(saved)
    fmu.freeFMUstate(restored)


def test_no_compiler_is_exit_1_and_nothing_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    monkeypatch.delenv("CC", raising=False)
    out = tmp_path / "out"
    assert main(["generate", str(EXAMPLE), "-o", str(out), "--target", "fmu"]) == 1
    assert "needs a C compiler" in capsys.readouterr().err and not out.exists()


def test_generate_returns_the_fmu_bytes():
    files = generate(_design(), "fmu")
    assert list(files) == ["paper.fmu"] and isinstance(files["paper.fmu"], bytes) and files["paper.fmu"][:2] == b"PK"


def test_another_design_validates_and_simulates_exactly(tmp_path):
    from spec_docs import minimal_doc

    from rftc.designer.spec.model import parse_spec

    doc = minimal_doc(1, 2)
    doc["name"], doc["codegen"] = "other", {"scalar": "float", "scheme": "rk4"}
    doc["controller"].update(u_min="-1/2", u_max=2)
    design = derive(parse_spec(doc))
    path = tmp_path / "other.fmu"
    path.write_bytes(generate(design, "fmu")["other.fmu"])
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["y", "r", "r_d1"]
    assert {"u_min", "u_max"} <= {v.name for v in md.modelVariables if v.causality == "parameter"}
    ref = build_shared(derive(parse_spec({**doc, "codegen": {"scheme": "rk4"}})), tmp_path / "recorder")
    ts = float(design.spec.ts)
    y, r = with_faults(*nominal_loop(ref, 1.0, ts, 600))
    u, xhat, fault, _ = _reference(design, y, r, tmp_path / "ref")
    res = fmpy.simulate_fmu(str(path), stop_time=y.size * ts, output_interval=ts, input=_signals(ts, y, r), output=["u", "x_hat_0", "xi_hat_1", "fault"])
    assert np.array_equal(res["u"][1:], u) and np.array_equal(res["x_hat_0"][1:], xhat[:, 0]) and np.array_equal(res["xi_hat_1"][1:], xhat[:, 2])
    assert np.array_equal(res["fault"][1:], fault) and (u == -0.5).any()  # the saturation path ran
