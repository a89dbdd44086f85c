"""The other targets for J joints (issue 22 item 3): the Cortex-M boards take the
multi-joint C99 (cross-compiled warning-free, the example run on QEMU's board tracks as
the host build does); the python target wraps it in a module with J-vector I/O, and the
FMU in an FMI 2.0 slave with J inputs and outputs (each giving the bits of the C the
reference checks).
Before, every target but c99 was exit 2 for a multi-joint spec."""

from __future__ import annotations

import copy
import dataclasses
import importlib
import math
import re
import shutil
import subprocess
import sys
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
from c_harness import STRICT, run
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from joint_docs import BASE, design
from test_joints_c import REPLAY_TOL, recorded

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.joints import derive_joints, parse_joints_spec
from rftc.designer.joints_at import joints_at_values
from rftc.designer.targets import get_joint_target, target_names
from rftc.designer.targets.c99.target import EXTRA_WARNINGS
from rftc.designer.targets.cortex_m4f.target import BOARDS, CFLAGS
from rftc.pipeline import certified_any
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.joints import build_joints_library
from rftc.verification.harness.joints_loop import replay
from rftc.verification.reference.law import ChannelsReference

ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"
HAVE_ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))


def _errors(out: str) -> list[float]:
    return [float(line.rsplit("=", 1)[1]) for line in out.splitlines() if "max |q - r|" in line]


def test_the_boards_carry_the_multi_joint_c_unchanged():
    design = certified_any(str(ARM))
    c99 = generate_files(design)
    for board in BOARDS:
        files = generate_files(design, board)
        assert set(files) == {"arm.h", "arm.c", "example_main.c", "startup.c", BOARDS[board].linker_script, "Makefile"}
        for name in ("arm.h", "arm.c", "example_main.c"):
            # the same C but the banner's template line
            strip = lambda t: re.sub(r"template [^ \n]+", "", t)  # noqa: E731
            assert strip(files[name]) == strip(c99[name]), (board, name)


@pytest.mark.skipif(not HAVE_ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
@pytest.mark.parametrize("board", sorted(BOARDS))
def test_cross_compiles_warning_free(tmp_path, board):
    design = certified_any(str(ARM))
    write_tree(tmp_path, generate_files(design, board))
    flags = [*BOARDS[board].cpu_flags, *CFLAGS, *EXTRA_WARNINGS, "-Werror"]
    run(["arm-none-eabi-gcc", *flags, "-c", "arm.c", "-o", "arm.o"], cwd=tmp_path)
    run(["make", "example.elf", f"CFLAGS={' '.join(CFLAGS[:2])}"], cwd=tmp_path)


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
def test_the_example_on_the_cortex_m4f_board_tracks_as_on_the_host(tmp_path):
    design = certified_any(str(ARM))
    write_tree(tmp_path / "board", generate_files(design, "cortex-m4f"))
    out = subprocess.run(["make", "run-example"], cwd=tmp_path / "board", capture_output=True, text=True, timeout=600, check=True).stdout
    write_tree(tmp_path / "host", generate_files(design))
    run(["gcc", *STRICT, "example_main.c", "arm.c", "-o", "ex", "-lm"], cwd=tmp_path / "host")
    host = run(["./ex"], cwd=tmp_path / "host")
    board, here = _errors(out), _errors(host)
    assert len(board) == 2 and board == pytest.approx(here, rel=1e-2) and max(board) < 1e-3, (out, host)
    assert "faults 0" in out


def test_every_target_takes_a_multi_joint_design():
    # before: every target but c99 was exit 2 for plant.joints
    assert all(get_joint_target(t).name == t for t in target_names())


def _module(tmp_path, design, tag):
    folder = tmp_path / tag
    write_tree(folder, generate_files(design, "python"))
    sys.path.insert(0, str(folder))
    try:
        sys.modules.pop(design.name, None)
        return importlib.import_module(design.name)
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop(design.name, None)


@pytest.mark.parametrize("kind", ["model", "matrix"])
def test_the_python_module_runs_the_c_the_reference_checks(tmp_path, kind):
    d = design(kind)
    mod = _module(tmp_path, d, "py")
    assert (mod.J, mod.N, mod.NX) == (2, 2, 10)
    y, r = recorded()
    ctrl = mod.Controller(y[0])
    taus = ctrl.run(y, r)
    # the same C through the verified ctypes harness, and the reference's replay of it
    lib = build_joints_library(dict(generate_files(d)), d, tmp_path / "c")
    s = lib.init(y[0])
    assert np.array_equal(taus, np.array([lib.step(s, y[k], r[k]) for k in range(len(y))]))
    assert np.array_equal(ctrl.xhat, lib.xhat(s)) and np.array_equal(ctrl.u, np.array(s.u[:]))
    assert replay(lib, ChannelsReference(d), y, r).passes(REPLAY_TOL)
    # step = run, sample by sample; inertia is the C's
    again = mod.Controller(y[0])
    assert np.array_equal(np.array([again.step(y[k], r[k]) for k in range(50)]), taus[:50])
    assert np.array_equal(again.inertia(y[3]), lib.inertia(y[3]))
    with pytest.raises(ValueError, match=r"y must have shape \(2,\)"):
        again.step([0.0], r[0])
    again.step([math.nan, 0.0], r[0])
    assert again.fault == 1 and again.faults == 1


def test_the_python_module_sets_each_joint(tmp_path):
    d = _tunable_design()
    mod = _module(tmp_path, d, "pyt")
    y, r = recorded()
    ctrl = mod.Controller(y[0])
    ctrl.set("joint.1.observer.bandwidth", 150.0)
    with pytest.raises(ValueError, match="refused"):
        ctrl.set("joint.0.observer.bandwidth", -1.0)
    with pytest.raises(ValueError, match="must be one of joint.0.observer.bandwidth"):
        ctrl.set("observer.bandwidth", 1.0)
    spec, calls = joints_at_values(d.spec, {"joint.1.observer.bandwidth": F(150)})
    lib = build_joints_library(dict(generate_files(d)), d, tmp_path / "c", setup=calls)
    s = lib.init(y[0])
    taus = ctrl.run(y, r)
    assert np.array_equal(taus, np.array([lib.step(s, y[k], r[k]) for k in range(len(y))]))
    assert replay(lib, ChannelsReference(derive_joints(spec)), y, r).passes(REPLAY_TOL)


def _tunable_design():
    plain = design("model")
    data = copy.deepcopy(BASE)
    data["codegen"] = {"tunable": ["observer.bandwidth"]}
    return derive_joints(dataclasses.replace(plain.spec, joints=parse_joints_spec(data).joints))


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_the_python_target_c_builds_strict(tmp_path, scalar):
    write_tree(tmp_path, generate_files(design("model", scalar=scalar), "python"))
    run(["gcc", *STRICT, "-c", "arm.c", "-o", "arm.o"], cwd=tmp_path)


def _fmu_taus(path: str, y: np.ndarray, r: np.ndarray, settings: dict[str, float] | None = None) -> tuple[np.ndarray, dict[str, float]]:
    md = read_model_description(path, validate=True)
    v = {x.name: x for x in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="j")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([v["y_0"].valueReference, v["y_1"].valueReference], list(y[0]))
    fmu.exitInitializationMode()
    for name, value in (settings or {}).items():
        fmu.setReal([v[name].valueReference], [value])
    ins = [v[f"y_{j}"].valueReference for j in range(2)] + [v[f"r_{j}" if i == 0 else f"r_{j}_d{i}"].valueReference for j in range(2) for i in range(3)]
    outs = [v["tau_0"].valueReference, v["tau_1"].valueReference]
    ts = float(v["Ts"].start)
    taus = []
    for k in range(len(y)):
        fmu.setReal(ins, [*y[k], *r[k].ravel()])
        fmu.doStep(k * ts, ts)
        taus.append(fmu.getReal(outs))
    gains = {name: fmu.getReal([v[name].valueReference])[0] for name in v if name.startswith(("j0_l_", "j1_l_"))}
    fmu.terminate()
    fmu.freeInstance()
    return np.array(taus), gains


def _arm_fmu(tmp_path, text: str, tag: str) -> tuple[str, object]:
    spec = tmp_path / f"{tag}.toml"
    spec.write_text(text)
    assert main(["generate", str(spec), "--target", "fmu", "-o", str(tmp_path / tag)]) == 0
    path = str(tmp_path / tag / "arm.fmu")
    assert subprocess.run([sys.executable, "-m", "fmpy", "validate", path], capture_output=True, text=True).stdout.strip() == "No problems found."
    return path, certified_any(str(spec))


def test_the_fmu_steps_the_c_the_reference_checks(tmp_path):
    path, d = _arm_fmu(tmp_path, ARM.read_text(), "plain")
    y, r = recorded()
    y, r = y[:400], r[:400]
    taus, _ = _fmu_taus(path, y, r)
    lib = build_joints_library(dict(generate_files(d)), d, tmp_path / "c")
    s = lib.init(y[0])
    assert np.array_equal(taus, np.array([lib.step(s, y[k], r[k]) for k in range(len(y))]))


def test_the_fmu_tunes_each_joint_and_its_gains_follow(tmp_path):
    text = ARM.read_text().replace('scheme = "euler"', 'scheme = "euler"\ntunable = ["observer.bandwidth"]')
    path, d = _arm_fmu(tmp_path, text, "tunable")
    y, r = recorded()
    y, r = y[:400], r[:400]
    taus, gains = _fmu_taus(path, y, r, {"j1_observer_bandwidth": 150.0})
    at, calls = joints_at_values(d.spec, {"joint.1.observer.bandwidth": F(150)})
    at_design = derive_joints(at)
    lib = build_joints_library(dict(generate_files(d)), d, tmp_path / "c", setup=calls)
    s = lib.init(y[0])
    assert np.array_equal(taus, np.array([lib.step(s, y[k], r[k]) for k in range(len(y))]))
    # joint 1's gains are the regenerated design's, joint 0's the spec's (K + 1/2 ulp)
    assert [gains[f"j1_l_{k}"] for k in range(1, 6)] == pytest.approx([float(v) for v in at_design.joints[1].ell], rel=1e-15)
    assert [gains[f"j0_l_{k}"] for k in range(1, 6)] == pytest.approx([float(v) for v in d.joints[0].ell], rel=1e-15)
