"""The multi-joint C (eq. 20): strict builds, J single-joint controllers when M0 is diagonal,
M0(q) against the arm model, agreement with the independent reference (replay and closed
loop), non-finite input, and planted faults that verification must catch."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import shutil
from fractions import Fraction as F
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from c_harness import STRICT, run
from joint_docs import ARM, BASE, design
from joint_mutants import FAULTS, transpose_m0

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.rigs.arm_model import forward_dynamics, inertia
from rftc.designer.spec.model import parse_spec
from rftc.verification.harness.build import build_library
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.joints import build_joints_library
from rftc.verification.harness.joints_loop import c_stepper, closed_loop, reference_stepper, replay, sinusoids
from rftc.verification.reference.law import ChannelsReference

KINDS = ("diagonal", "matrix", "model")
#: the replay's bound on |C − reference| relative to each signal's largest value (double):
#: measured ≤ 5e-16 (rounding order of the M0 products and the solve); a fault of 1e-6 in
#: one M0 entry moves τ by ≥ 1e-9 of its range, so 1e-12 separates the two by 1e3 both ways
REPLAY_TOL = 1e-12
TS = 1e-4
SAMPLES = 1500
TRUE_ARM = dataclasses.replace(ARM, links=tuple(dataclasses.replace(k, mass=k.mass * F(6, 5)) for k in ARM.links)).map(float)


def accel(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, t: float) -> np.ndarray:
    """The true arm (links 20 % heavier than the nominal), viscous friction, a disturbance on link 2."""
    w = np.array([0.0, 0.2 * math.sin(2 * math.pi * 3 * t)])
    return np.array(forward_dynamics(list(q), list(qd), list(tau - 0.05 * qd + w), TRUE_ARM, math))


def references(samples: int = SAMPLES) -> np.ndarray:
    return sinusoids([0.1, 0.06], [1.0, 2.5], 2, TS, samples)


@lru_cache(maxsize=1)
def recorded() -> tuple[np.ndarray, np.ndarray]:
    """y, r of the reference in closed loop (M0 = model) on the true arm: the replay's input.
    Its torque saturates at ±50 N·m and the arm swings wide (several rad): the replay then
    covers saturation and a wide range of q."""
    r = references()
    run_ = closed_loop(reference_stepper(ChannelsReference(design("model")), np.zeros(2)), accel, r, TS, np.zeros(2), substeps=2)
    return run_.q, r


def library(d, tmp_path, mutate=None, kind="matrix"):
    files = dict(generate_files(d))
    if mutate is not None:
        files[f"{d.name}.c"] = mutate(files[f"{d.name}.c"], kind)
    return build_joints_library(files, d, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scalar", ["double", "float"])
@pytest.mark.parametrize("scheme", ["euler", "rk4"])
def test_strict_gcc_clang_and_cxx_header(tmp_path, kind, scalar, scheme):
    d = design(kind, scheme, scalar)
    write_tree(tmp_path, generate_files(d))
    compilers = ["gcc"] + (["clang"] if shutil.which("clang") else [])
    if len(compilers) == 1 and os.environ.get("RFTC_REQUIRE_CLANG"):
        pytest.fail("RFTC_REQUIRE_CLANG is set but clang is not installed")
    for cc in compilers:
        run([cc, *STRICT, "-c", "arm.c", "-o", f"arm-{cc}.o"], cwd=tmp_path)
        run([cc, *STRICT, "example_main.c", "arm.c", "-o", f"example-{cc}", "-lm"], cwd=tmp_path)
    probe = tmp_path / "probe.cpp"
    probe.write_text('#include "arm.h"\nint main() { arm_state s; (void)s; return ARM_J == 2 ? 0 : 1; }\n')
    run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fsyntax-only", f"-I{tmp_path}", str(probe)])
    # the example tracks its nominal plant: both joints within 1e-3 rad over the last second
    out = run([f"./example-{compilers[0]}"], cwd=tmp_path)
    errors = [float(line.rsplit("=", 1)[1]) for line in out.splitlines() if "max |q - r|" in line]
    assert len(errors) == 2 and max(errors) < 1e-3, out


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_sanitizers_report_nothing_on_the_example(tmp_path, kind):
    write_tree(tmp_path, generate_files(design(kind)))
    run(["gcc", *STRICT, "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "example_main.c", "arm.c", "-o", "ex", "-lm"], cwd=tmp_path)
    out = run(["./ex"], cwd=tmp_path)
    assert "faults 0" in out and "runtime error" not in out and "Sanitizer" not in out


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["euler", "rk4"])
def test_a_diagonal_m0_is_j_single_joint_controllers_bit_for_bit(tmp_path, scheme):
    """Decentralised: joint j is the single-joint controller with ψ0 = 1/M0_jj, the one that
    is verified on its own (its C against the CasADi reference); same bits, every sample."""
    d = design("diagonal", scheme)
    joints = build_joints_library(dict(generate_files(d)), d, tmp_path / "joints")
    singles = []
    for j, jd in enumerate(d.joints):
        m0 = d.spec.inertia.matrix[j][j]
        doc = {
            "name": f"single{j + 1}",
            "plant": {"order": 2, "input_gain": str(1 / m0)},
            "disturbance": {"order": jd.m},
            "controller": {"rho": "7/10", "gains": [str(v) for v in jd.c], "u_min": -50, "u_max": 50},
            "observer": {"iota": "-2/15", "gains": [str(v) for v in jd.ell]},
            "sampling": {"period": "1e-4"},
            "codegen": {"scheme": scheme},
        }
        sd = derive(parse_spec(doc))
        folder = tmp_path / sd.name
        write_tree(folder, generate_files(sd))
        singles.append(build_library(folder, sd.name))
    y, r = recorded()
    s_joint = joints.init(y[0])
    s_single = [c.init(float(y[0][j])) for j, c in enumerate(singles)]
    for k in range(len(y)):
        tau = joints.step(s_joint, y[k], r[k])
        for j, c in enumerate(singles):
            assert tau[j] == c.step(s_single[j], float(y[k][j]), list(r[k][j])), (k, j)
    flat = np.concatenate([np.array(s.xhat[:]) for s in s_single])
    assert np.array_equal(joints.xhat(s_joint), flat)


def test_model_m0_in_c_is_the_arm_model(tmp_path):
    lib = library(design("model"), tmp_path)
    rng = np.random.default_rng(7)
    params = ARM.map(float)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 2)
        m = np.array(inertia(list(q), params, math))
        c = lib.inertia(q)
        worst = max(worst, float(np.max(np.abs(c - m)) / np.max(np.abs(m))))
        assert np.array_equal(c, c.T)
    assert worst < 1e-15


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scheme", ["euler", "rk4"])
def test_replay_agrees_with_the_reference(tmp_path, kind, scheme):
    d = design(kind, scheme)
    result = replay(library(d, tmp_path), ChannelsReference(d), *recorded())
    assert result.passes(REPLAY_TOL), result


def test_float_replay_agrees_to_float_precision(tmp_path):
    d = design("model", "euler", "float")
    result = replay(library(d, tmp_path), ChannelsReference(d), *recorded())
    assert result.passes(1e-4), result


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["matrix", "model"])
def test_closed_loop_c_follows_the_reference_and_tracks(tmp_path, kind):
    # ±1000 N·m: never reached (peak 84). At ±50 the finite-time law's start-up transient
    # saturates and this loop diverges, C and reference alike (the replay's recording)
    d = design(kind, limit=1000)
    r = references(3000)
    c_run = closed_loop(c_stepper(library(d, tmp_path), np.zeros(2)), accel, r, TS, np.zeros(2), substeps=2)
    ref_run = closed_loop(reference_stepper(ChannelsReference(d), np.zeros(2)), accel, r, TS, np.zeros(2), substeps=2)
    assert np.max(np.abs(c_run.q - ref_run.q)) < 1e-9  # rad; amplitudes 0.1 and 0.06
    if kind == "model":  # and it tracks over the last 0.1 s (measured 5e-7 rad)
        assert np.max(np.abs(c_run.error[2000:])) < 1e-5


def test_non_finite_input_holds_the_state(tmp_path):
    lib = library(design("model"), tmp_path)
    y, r = recorded()
    s = lib.init(y[0])
    for k in range(10):
        good = lib.step(s, y[k], r[k])
    held = lib.xhat(s)
    for bad_y, bad_r in (([math.nan, 0.0], None), ([0.0, math.inf], None), (None, (1, 2, -math.inf))):
        yy, rr = np.array(y[10]), np.array(r[10])
        if bad_y is not None:
            yy = np.array(bad_y)
        else:
            rr[bad_r[0], bad_r[1]] = bad_r[2]
        tau = lib.step(s, yy, rr)
        assert np.array_equal(tau, good) and np.array_equal(lib.xhat(s), held) and s.fault == 1
    assert s.faults == 3
    lib.step(s, y[10], r[10])
    assert s.fault == 0 and np.all(np.isfinite(lib.xhat(s)))


def test_run_is_k_steps(tmp_path):
    lib = library(design("model", "rk4"), tmp_path)
    y, r = recorded()
    a, b = lib.init(y[0]), lib.init(y[0])
    batch = lib.run(a, y, r)
    one = np.array([lib.step(b, y[k], r[k]) for k in range(len(y))])
    assert np.array_equal(batch, one) and np.array_equal(lib.xhat(a), lib.xhat(b))


@pytest.mark.parametrize("kind", ["matrix", "model"])
@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_planted_faults_fail_the_replay(tmp_path, kind, fault):
    d = design(kind)
    result = replay(library(d, tmp_path, FAULTS[fault], kind), ChannelsReference(d), *recorded())
    assert not result.passes(REPLAY_TOL), result
    # and by far: the fault's size, not the tolerance, decides
    assert max(result.tau, result.xhat) > 100 * REPLAY_TOL


@pytest.mark.parametrize("kind", ["matrix", "model"])
def test_a_transposed_m0_is_no_fault_for_a_symmetric_m0(tmp_path, kind):
    """The text differs, the bits do not: M0 is symmetric (the spec checks it exactly, the
    model is by construction), so τ = M0ᵀ·v is the same product in the same order."""
    d = design(kind)
    base, flipped = library(d, tmp_path / "a"), library(d, tmp_path / "b", transpose_m0, kind)
    y, r = recorded()
    assert np.array_equal(base.run(base.init(y[0]), y, r), flipped.run(flipped.init(y[0]), y, r))


def test_the_reference_sees_an_m0_that_differs_from_the_c():
    """The reference really uses its M0: 1e-6 off in one entry moves its τ by ≥ 1e-9 of τ's range."""
    d = design("matrix")
    m = np.array([[float(v) for v in row] for row in d.spec.inertia.matrix])
    off = m.copy()
    off[0, 1] = off[1, 0] = m[0, 1] * (1 + 1e-6)
    y, r = recorded()
    a, b = ChannelsReference(d), ChannelsReference(d, lambda q: off)
    sa, sb = a.initial(y[0]), b.initial(y[0])
    ta = np.array([a.step(sa, y[k], r[k]) for k in range(200)])
    tb = np.array([b.step(sb, y[k], r[k]) for k in range(200)])
    assert np.max(np.abs(ta - tb)) / np.max(np.abs(ta)) > 1e-9


def test_base_doc_is_unchanged():
    assert BASE["plant"]["joints"] == 2  # the fixtures above depend on J = 2


def test_the_golden_two_link_arm_builds_strictly_and_its_example_tracks(tmp_path):
    golden = Path(__file__).resolve().parents[1] / "generated" / "two-link-arm"
    for f in golden.iterdir():
        shutil.copy(f, tmp_path / f.name)
    run(["gcc", *STRICT, "example_main.c", "arm.c", "-o", "ex", "-lm"], cwd=tmp_path)
    out = run(["./ex"], cwd=tmp_path)
    errors = [float(line.rsplit("=", 1)[1]) for line in out.splitlines() if "max |q - r|" in line]
    assert len(errors) == 2 and max(errors) < 1e-3 and "faults 0" in out, out


def test_init_with_a_non_finite_measurement_flags_it(tmp_path):
    lib = library(design("model"), tmp_path)
    s = lib.init(np.array([0.2, math.nan]))
    x = lib.xhat(s)
    assert s.fault == 1 and s.faults == 1 and x[0] == 0.2 and x[5] == 0.0 and np.all(np.isfinite(x))


#: libm's functions a controller's C could reference, at both precisions
_LIBM_NAMES = {f + suffix for f in ("pow", "exp2", "log2", "fabs", "copysign", "log", "exp", "sin", "cos") for suffix in ("", "f")}


@pytest.mark.parametrize("how", ["libm", "exp2log2"])
@pytest.mark.parametrize("scalar, scheme", [("double", "euler"), ("float", "euler"), ("double", "rk4")])
def test_the_header_names_exactly_the_libm_functions_the_object_references(tmp_path, how, scalar, scheme):
    # the second method: the symbols the compiled object leaves to libm (-fno-builtin keeps
    # gcc from open-coding fabs and copysign, so every call the C makes shows in nm -u)
    found = design("model", scheme, scalar, pow=how)
    for d in (found, found.baseline()):
        files = generate_files(d)
        write_tree(tmp_path / d.name, {f"{d.name}.c": files[f"{d.name}.c"], f"{d.name}.h": files[f"{d.name}.h"]})
        run(["gcc", "-std=c99", "-O0", "-fno-builtin", "-c", f"{d.name}.c", "-o", "c.o"], cwd=tmp_path / d.name)
        undefined = set(run(["nm", "-u", "c.o"], cwd=tmp_path / d.name).split())
        [named] = re.findall(r"\* \(([a-z0-9_, ]+)\) and literal suffixes", files[f"{d.name}.h"])
        assert set(named.split(", ")) - {"none"} == undefined & _LIBM_NAMES, (d.name, named)
