"""NAME_run(s, K, y, r, u) against K calls of NAME_step: the same bits, the same state."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from c_harness import build_shared
from recorded import nominal_loop, with_faults
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec, parse_spec

SAMPLES = 1500


def _designs(example_path):
    paper = load_spec(example_path)
    doc = minimal_doc(3, 2)
    doc["name"], doc["codegen"] = "sat", {"scheme": "rk4"}
    doc["controller"].update(u_min="-1/2", u_max="1/2")
    return {
        "paper": derive(paper),
        "paper_gpic": derive(paper.linear_baseline()),
        "sat_rk4": derive(parse_spec(doc)),
    }


@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize("which", ["paper", "paper_gpic", "sat_rk4"])
def test_run_is_k_calls_of_step(tmp_path, example_path, which, scalar):
    import dataclasses

    base = _designs(example_path)[which]
    spec = base.spec
    recorder = build_shared(base, tmp_path / "double")
    y, r = with_faults(*nominal_loop(recorder, float(spec.psi0), float(spec.ts), SAMPLES))
    design = derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))
    ctrl = build_shared(design, tmp_path / scalar)
    dtype = np.float32 if scalar == "float" else np.float64

    by_step = ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(by_step, float(dtype(y[0])))
    u_step = np.array([ctrl.step(by_step, float(y[k]), list(r[k])) for k in range(SAMPLES)], dtype=dtype)

    run = getattr(ctrl.lib, f"{design.name}_run")
    run.restype = None
    real_p = ctypes.POINTER(ctrl.real)
    run.argtypes = [ctypes.POINTER(ctrl.State), ctypes.c_long, real_p, real_p, real_p]
    by_run = ctrl.new_state([0.0] * ctrl.nx)
    ctrl.init(by_run, float(dtype(y[0])))
    yc, rc = np.ascontiguousarray(y, dtype), np.ascontiguousarray(r, dtype)
    u_run = np.full(SAMPLES, 7.0, dtype)
    half = SAMPLES // 2  # two calls, to show the state carries over between them
    run(ctypes.byref(by_run), half, yc.ctypes.data_as(real_p), rc.ctypes.data_as(real_p), u_run.ctypes.data_as(real_p))
    run(
        ctypes.byref(by_run),
        SAMPLES - half,
        yc[half:].ctypes.data_as(real_p),
        rc[half:].ctypes.data_as(real_p),
        u_run[half:].ctypes.data_as(real_p),
    )

    assert u_run.tobytes() == u_step.tobytes()
    assert bytes(by_run) == bytes(by_step)
    assert by_step.faults == 3  # the planted faults were seen, so the fault path ran too
    assert np.isfinite(u_step).all() and np.abs(u_step).max() > 0

    before = bytes(by_run)
    run(ctypes.byref(by_run), 0, yc.ctypes.data_as(real_p), rc.ctypes.data_as(real_p), u_run.ctypes.data_as(real_p))
    assert bytes(by_run) == before  # K = 0 touches nothing
