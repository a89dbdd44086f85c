"""The FMU checks its arguments (issue 27, item 5): a start time, a step size and the end of
a step outside the bounds the wrapper states, a value reference of no variable, a call out
of FMI 2.0's state machine, or a saved state it did not make is fmi2Error, at once; and a
fuzz of the fmi2 calls (random order and values) under AddressSanitizer and UBSan finds
nothing. Before: fmi2DoStep with h = inf or 1e300 never returned, a NaN, inf or 1e20
start time was taken (and the steps then did not advance), and the fuzz below hung."""

from __future__ import annotations

import math
import time
import zipfile

import fmpy
import pytest
from conftest import EXAMPLE
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmu_fuzz import build, run

from rftc.cli import main
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec

FUZZ_CALLS, FUZZ_SEED = 50_000, 27


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmu")
    assert main(["generate", str(EXAMPLE), "-o", str(folder), "--target", "fmu"]) == 0
    with zipfile.ZipFile(folder / "paper.fmu") as archive:
        archive.extractall(folder / "unzipped")
    return folder / "unzipped"


def _slave(folder, start=0.0, initialise=True):
    md = fmpy.read_model_description(str(folder))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier="paper", instanceName="t")
    fmu.instantiate()
    if initialise:
        fmu.setupExperiment(startTime=start)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


@pytest.mark.parametrize("start", [math.nan, math.inf, -math.inf, 1e20, -1e20])
def test_a_start_time_outside_the_bounds_is_refused(unzipped, start):
    fmu, _ = _slave(unzipped, initialise=False)
    try:
        with pytest.raises(FMICallException):
            fmu.setupExperiment(startTime=start)
    finally:
        fmu.freeInstance()


@pytest.mark.parametrize("h", [math.inf, 1e300, 1e20, math.nan, -1e-4, 1e-4 * 1e6 * 1.001])
def test_a_step_size_outside_the_bounds_is_refused_at_once(unzipped, h):
    fmu, _ = _slave(unzipped)
    try:
        start = time.process_time()
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, h)
        assert time.process_time() - start < 1.0  # refused, not run (h = inf never returned)
        fmu.doStep(0.0, 1e-4)  # and the FMU is still usable
    finally:
        fmu.freeInstance()


def test_the_largest_allowed_start_time_still_advances_every_sample(unzipped):
    ts = 1e-4
    t0 = ts * (2**30 - 10)  # next to the bound, where t0 + k*Ts still resolves each sample
    fmu, vr = _slave(unzipped, start=t0)
    try:
        fmu.setReal([vr["y"]], [0.01])
        for k in range(5):
            fmu.doStep(t0 + k * ts, ts)
        # five samples taken: the estimate moved from its start 0.01 towards nothing else
        assert fmu.getReal([vr["x_hat_0"]]) != [0.0]
        with pytest.raises(FMICallException):
            fmu.doStep(t0 + 5 * ts, t0)  # would end beyond the bound
    finally:
        fmu.freeInstance()


def test_calls_out_of_the_state_machine_are_refused(unzipped):
    fmu, vr = _slave(unzipped, initialise=False)
    try:
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, 1e-4)  # before initialisation
        with pytest.raises(FMICallException):
            fmu.terminate()  # FMI 2.0: only from a stepping slave
        with pytest.raises(FMICallException):
            fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            fmu.getReal([10_000])  # no such value reference
    finally:
        fmu.freeInstance()


def test_a_damaged_serialized_state_is_refused(unzipped):
    fmu, vr = _slave(unzipped)
    try:
        fmu.doStep(0.0, 1e-4)
        state = fmu.getFMUstate()
        blob = bytearray(fmu.serializeFMUstate(state))
        # the mode field sits at the end of the saved struct: make it no mode at all
        blob[-8:] = b"\x7f" * 8  # (and the padding after it)
        with pytest.raises(FMICallException):
            fmu.deSerializeFMUstate(bytes(blob))
        fmu.freeFMUstate(state)
    finally:
        fmu.freeInstance()


def test_a_fuzz_of_the_fmi2_calls_under_asan_finds_nothing(tmp_path):
    design = derive(load_spec(EXAMPLE))
    exe = build(design, tmp_path)
    done = run(exe, design, FUZZ_CALLS, FUZZ_SEED, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith(f"fuzz: {FUZZ_CALLS} calls"), done.stdout
    assert "ERROR: AddressSanitizer" not in done.stderr and "runtime error" not in done.stderr, done.stderr[-3000:]
