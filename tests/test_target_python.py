"""rftc generate --target python: the module builds the C, and runs it bit for bit.

The reference is the same generated C called through the tests' own ctypes harness
(tests/c_harness.py, one NAME_step per sample), never the module under test.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from c_harness import build_shared
from conftest import EXAMPLE
from recorded import nominal_loop, with_faults

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec

SAMPLES = 2000
_COUNTER = itertools.count()


def _import(folder: Path, name: str):
    """Import ``folder/name.py`` under a fresh module name (tests import several of them)."""
    spec = importlib.util.spec_from_file_location(f"{name}_{next(_COUNTER)}", folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _design(example_path, scalar):
    spec = load_spec(example_path)
    return derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    design = _design(EXAMPLE, "double")
    ctrl = build_shared(design, tmp_path_factory.mktemp("recorder"))
    return with_faults(*nominal_loop(ctrl, float(design.spec.psi0), float(design.spec.ts), SAMPLES))


def test_cli_writes_the_c99_sources_and_the_module(tmp_path, example_path):
    out = tmp_path / "py"
    assert main(["generate", str(example_path), "-o", str(out), "--target", "python"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["paper.c", "paper.h", "paper.py"]
    c99 = generate_files(derive(load_spec(example_path)))
    assert (out / "paper.c").read_text() == c99["paper.c"] and (out / "paper.h").read_text() == c99["paper.h"]
    assert main(["generate", str(example_path), "-o", str(out), "--target", "python"]) == 0  # its own files


def test_the_module_is_lint_clean(tmp_path, example_path):
    (tmp_path / "paper.py").write_text(generate_files(derive(load_spec(example_path)), "python")["paper.py"])
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--isolated", "--line-length", "160", "paper.py"], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_step_and_run_are_the_c_bit_for_bit(tmp_path, example_path, recorded, scalar):
    y, r = recorded
    design = _design(example_path, scalar)
    dtype = np.float32 if scalar == "float" else np.float64
    for name, text in generate_files(design, "python").items():
        (tmp_path / name).write_text(text)
    module = _import(tmp_path, design.name)
    assert module.DTYPE is dtype and (module.N, module.M, module.NX) == (design.n, design.m, design.N)

    ref = build_shared(design, tmp_path / "ref")
    state = ref.new_state([0.0] * ref.nx)
    ref.init(state, float(dtype(y[0])))
    u_ref = np.array([ref.step(state, float(y[k]), list(r[k])) for k in range(SAMPLES)], dtype=dtype)

    batch = module.Controller(y[0])
    u_run = batch.run(y, r)
    assert u_run.dtype == dtype and u_run.tobytes() == u_ref.tobytes()
    assert batch.xhat.tobytes() == np.array(state.xhat, dtype=dtype).tobytes()
    assert (batch.u, batch.fault, batch.faults) == (state.u, state.fault, state.faults) and batch.faults == 3

    single = module.Controller(y[0])
    u_step = np.array([single.step(y[k], r[k] if k % 2 else list(r[k])) for k in range(SAMPLES)], dtype=dtype)
    assert u_step.tobytes() == u_ref.tobytes()


def test_state_access_copy_and_halves(tmp_path, example_path, recorded):
    y, r = recorded
    design = _design(example_path, "double")
    for name, text in generate_files(design, "python").items():
        (tmp_path / name).write_text(text)
    module = _import(tmp_path, design.name)
    ctrl = module.Controller(0.5)
    assert ctrl.xhat.tolist() == [0.5, 0, 0, 0, 0] and (ctrl.u, ctrl.fault, ctrl.faults) == (0.0, 0, 0)
    xhat = [0.01, -0.2, 3.0, 40.0, -500.0]
    ctrl.xhat, ctrl.u = xhat, 1e-5
    assert ctrl.xhat.tolist() == xhat and ctrl.u == 1e-5

    ref = build_shared(design, tmp_path / "ref")
    state = ref.new_state(xhat, 1e-5)
    twin = ctrl.copy()
    assert ctrl.step(y[9], r[9]) == ref.step(state, float(y[9]), list(r[9]))
    assert ctrl.xhat.tolist() == list(state.xhat) and twin.xhat.tolist() == xhat  # the copy did not move

    u = twin.law(r[9])
    twin.observe(y[9], u)
    assert u == state.u and twin.xhat.tolist() == list(state.xhat)  # law + observe = step

    ctrl.step(float("nan"), r[10])
    assert ctrl.fault == 1 and ctrl.faults == 1
    ctrl.reset(0.25)
    assert ctrl.xhat.tolist() == [0.25, 0, 0, 0, 0] and ctrl.faults == 0


def test_bad_shapes_are_one_clear_error(tmp_path, example_path):
    for name, text in generate_files(derive(load_spec(example_path)), "python").items():
        (tmp_path / name).write_text(text)
    ctrl = _import(tmp_path, "paper").Controller()
    with pytest.raises(ValueError, match=r"r \(r, r', ..., r\^\(N\)\) must be 3 numbers"):
        ctrl.step(0.0, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"run needs y of shape \(K,\) and r of shape \(K, 3\)"):
        ctrl.run(np.zeros(4), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="xhat must be 5 numbers"):
        ctrl.xhat = [1.0]
    y = np.zeros(3)
    with pytest.raises(ValueError, match="out must be a fresh"):
        ctrl.run(y, np.zeros((3, 3)), out=y)


def test_the_library_is_cached_and_rebuilt_when_the_c_changes(tmp_path, example_path):
    for name, text in generate_files(derive(load_spec(example_path)), "python").items():
        (tmp_path / name).write_text(text)
    module = _import(tmp_path, "paper")
    first = module.build()
    assert first.parent == tmp_path / "_build" and module.build() == first
    source = tmp_path / "paper.c"
    source.write_text(source.read_text() + "\n/* edited */\n")
    assert module.build() != first


def test_no_compiler_is_a_clear_error(tmp_path, example_path):
    for name, text in generate_files(derive(load_spec(example_path)), "python").items():
        (tmp_path / name).write_text(text)
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tmp_path / "nowhere")
    code = "import paper\ntry:\n    paper.Controller()\nexcept paper.CompilerNotFound as exc:\n    print(exc)\n"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("paper: no C compiler found (looked for $CC, cc, gcc, clang)")
    assert not (tmp_path / "_build").exists()


@pytest.mark.parametrize(("n", "m", "scalar"), [(1, 1, "double"), (3, 2, "float")])
def test_other_orders_run_as_their_c(tmp_path, n, m, scalar):
    from spec_docs import minimal_doc

    from rftc.designer.spec.model import parse_spec

    doc = minimal_doc(n, m)
    doc["name"], doc["codegen"] = f"o{n}{m}", {"scalar": scalar, "scheme": "rk4"}
    doc["controller"].update(u_min=-2, u_max=2)
    design = derive(parse_spec(doc))
    for name, text in generate_files(design, "python").items():
        (tmp_path / name).write_text(text)
    module = _import(tmp_path, design.name)
    ref = build_shared(design, tmp_path / "ref")
    y, r = nominal_loop(ref, 1.0, float(design.spec.ts), 400)
    state = ref.new_state([0.0] * ref.nx)
    ref.init(state, float(y[0]))
    u_ref = [ref.step(state, float(y[k]), list(r[k])) for k in range(y.size)]
    ctrl = module.Controller(y[0])
    assert ctrl.run(y, r).tolist() == u_ref and ctrl.xhat.tolist() == list(state.xhat)
    single = module.Controller(y[0])
    assert [single.step(y[k], r[k]) for k in range(y.size)] == u_ref


def test_a_name_that_shadows_a_python_module_is_exit_2(tmp_path, capsys):
    from spec_docs import minimal_doc, write

    doc = minimal_doc(2, 1)
    doc["name"] = "ctypes"
    spec = write(doc, tmp_path / "s.toml")
    out = tmp_path / "out"
    assert main(["generate", str(spec), "-o", str(out), "--target", "python"]) == 2
    assert "name: must not be the name of a Python module" in capsys.readouterr().err and not out.exists()
    assert main(["generate", str(spec), "-o", str(out)]) == 0  # the C targets do not care
