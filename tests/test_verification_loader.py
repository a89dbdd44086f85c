"""The C loader: compile, ctypes struct mirror, replay and closed loop through the driver.

Uses the hand-written stand-in of the C API (``fake_c.py``), which computes the same
equations as the reference in the same order, and a broken variant of it.
"""

from __future__ import annotations

import numpy as np
import pytest
from fake_c import write_fake_c
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.errors import CheckFailed, SpecError
from rftc.designer.spec.model import load_spec, parse_spec
from rftc.verification.experiments import sinusoid_reference
from rftc.verification.harness.build import build_library
from rftc.verification.harness.loop import c_closed_loop, replay, replay_sync
from rftc.verification.plants.chain import chain_plant
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.loop import Signals, simulate


@pytest.fixture(scope="module")
def chain_case(tmp_path_factory):
    """A finite-time n = 2, m = 2 design on the exact chain, its reference run and the fake C."""
    design = derive(parse_spec(minimal_doc(2, 2)))
    plant = chain_plant(2, design.spec.ts, design.spec.psi0, (0.5, -0.2), (0.1, 0.0))
    t = np.arange(3000) * float(design.spec.ts)
    signals = Signals(t, sinusoid_reference(2, 0.3, 1.0, t), np.zeros(t.size))
    ref = simulate(ReferenceController.from_design(design), plant, signals)
    c_dir = write_fake_c(design, tmp_path_factory.mktemp("fake"))
    return design, plant, signals, ref, build_library(c_dir, design.name, plant.model)


def test_struct_mirror_and_orders(chain_case):
    design, *_, lib = chain_case
    assert (lib.n, lib.m, lib.nx) == (2, 2, 4)
    assert lib.layout_ok
    s = lib.init(0.25)
    assert list(s.xhat) == [0.25, 0.0, 0.0, 0.0] and s.u == 0.0 and s.faults == 0


def test_replays_and_closed_loop_agree_with_the_reference(chain_case):
    _, plant, signals, ref, lib = chain_case
    free = replay(lib, ref.y, ref.r)
    assert np.abs(free.u - ref.u).max() <= 1e-12 * np.abs(ref.u).max()
    sync = replay_sync(lib, ref.y, ref.r, ref.xhat, ref.u)
    assert np.abs(sync.xhat[:-1] - ref.xhat[1:]).max(axis=0) == pytest.approx(0.0, abs=1e-12 * np.abs(ref.xhat).max())
    loop = c_closed_loop(lib, plant, signals)
    assert np.abs(loop.output - ref.output).max() <= 1e-9
    assert loop.y[0] == ref.y[0] and loop.x.shape == ref.x.shape


def test_a_fault_in_the_c_shows_in_the_one_sample_replay(chain_case, tmp_path):
    design, plant, _, ref, _ = chain_case
    lib = build_library(write_fake_c(design, tmp_path, mutation="gain"), design.name)
    sync = replay_sync(lib, ref.y, ref.r, ref.xhat, ref.u)
    assert np.abs(sync.u - ref.u).max() > 1e-8 * np.abs(ref.u).max()


def test_missing_and_broken_sources(tmp_path):
    with pytest.raises(SpecError, match="must contain t.h and t.c"):
        build_library(tmp_path, "t")
    (tmp_path / "t.h").write_text("int t_x;\n")
    (tmp_path / "t.c").write_text("this is not C\n")
    with pytest.raises(CheckFailed, match="does not compile"):
        build_library(tmp_path, "t")


def test_layout_mismatch_is_detected(tmp_path, example_path):
    design = derive(load_spec(example_path))
    c_dir = write_fake_c(design, tmp_path)
    header = c_dir / "paper.h"
    header.write_text(header.read_text().replace("xhat0_lo; }", "xhat0_lo; double extra; }"))
    lib = build_library(c_dir, "paper")
    assert not lib.layout_ok
    with pytest.raises(CheckFailed, match="layout"):
        lib.init(0.0)


def _run_check(lib, ref):
    from rftc.verification.checks.verify import api_checks

    return next(c for c in api_checks(lib.prefix, lib, ref) if c.name == "run = K steps")


def test_the_run_check_passes_k_steps_and_fails_a_wrong_or_missing_run(chain_case, tmp_path):
    design, *_, ref, lib = chain_case
    assert _run_check(lib, ref).passed
    # a run that skips the first sample's step is not K steps
    skip = write_fake_c(design, tmp_path / "skip")
    source = skip / f"{design.name}.c"
    source.write_text(source.read_text().replace("for (k = 0; k < K; ++k)", "for (k = 1; k < K; ++k)"))
    assert not _run_check(build_library(skip, design.name), ref).passed
    gone = write_fake_c(design, tmp_path / "gone")
    source = gone / f"{design.name}.c"
    text = source.read_text()
    source.write_text(text[: text.index(f"void {design.name}_run(")])
    check = _run_check(build_library(gone, design.name), ref)
    assert not check.passed and "missing" in check.note
