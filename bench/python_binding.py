"""Python binding benchmark: what one step costs from Python, and ``Controller.run`` throughput.

Run: python bench/python_binding.py [--smoke]     (cffi rows need ``pip install cffi``)

The paper's design, generated with ``--target python`` into a temporary folder, double
and float. Inputs: a closed loop around the nominal chain x^(n) = ψ0·u + ξ(t) (exact
zero-order hold, ξ = 2 + 5·sin(πt)), r = 5°·sin(2πt) and its derivatives, recorded once
with the double controller, so every step sees the small errors of a tracking loop.

1. One call per sample (ns per call, median of ROUNDS rounds of CALLS calls over
   consecutive samples; each includes the Python ``for`` loop that makes the calls):
   a. ``Controller.step(y, r)`` of the generated module (ctypes), r a list;
   b. the same with r a numpy row;
   c. a bare ctypes call of ``NAME_step`` with argtypes, state and r prebuilt;
   d. cffi's API mode: an extension compiled from NAME.c by cffi, state and r prebuilt;
   e. the C alone: ns per step of one ``Controller.run`` over the same samples.
   The overhead of a way of calling is its time minus e.
2. ``Controller.run`` (one ``NAME_run`` call) at K = 1e4, 1e5, 1e6 samples: steps/s,
   the median and the fastest of ROUNDS rounds, the input conversion included.
On a shared machine the fastest round is the least disturbed: the goal is judged on it,
and the median beside it shows what the load did.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import report

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.spec.model import load_spec
from rftc.designer.targets.python.target import state_fields

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"
GOAL_RUN = 1e7  # steps/s through Controller.run at 1e6 samples


@dataclasses.dataclass(frozen=True)
class Sizes:
    samples: tuple[int, ...]
    calls: int
    rounds: int


FULL, SMOKE = Sizes((10_000, 100_000, 1_000_000), 100_000, 7), Sizes((1000, 2000), 2000, 2)


def _design(scalar: str) -> Design:
    spec = load_spec(EXAMPLE)
    return derive(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar=scalar)))


def _module(design: Design, folder: Path) -> Any:
    folder.mkdir(parents=True)
    for name, text in generate_files(design, "python").items():
        (folder / name).write_text(text)
    spec = importlib.util.spec_from_file_location(f"{design.name}_{design.spec.codegen.scalar}", folder / f"{design.name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def record(module: Any, design: Design, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, r) of the closed loop around the nominal chain, exact ZOH of x^(n) = ψ0·u + ξ."""
    n, ts, psi0 = design.n, float(design.spec.ts), float(design.spec.psi0)
    t = np.arange(samples) * ts
    w, a = 2 * math.pi, math.radians(5)
    r = np.stack([a * w**i * np.sin(w * t + i * math.pi / 2) for i in range(n + 1)], axis=1)
    x = [0.0] * n
    ctrl = module.Controller(0.0)
    y = np.empty(samples)
    rows = r.tolist()
    powers = [ts**j / math.factorial(j) for j in range(n + 1)]
    for k in range(samples):
        y[k] = x[0]
        top = psi0 * ctrl.step(x[0], rows[k]) + 2.0 + 5.0 * math.sin(math.pi * t[k])
        x = [sum(powers[j - i] * x[j] for j in range(i, n)) + powers[n - i] * top for i in range(n)]
    return y, r


def _median_ns(run: Any, calls: int, rounds: int) -> float:
    return _timed(run, calls, rounds)[0]


def _timed(run: Any, calls: int, rounds: int) -> tuple[float, float]:
    """(median, fastest) ns per call over ``rounds`` rounds: on a shared machine the
    fastest round is the least disturbed one, the median what a user typically sees."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter_ns()
        run()
        times.append((time.perf_counter_ns() - start) / calls)
    return statistics.median(times), min(times)


def _cffi_step(design: Design, folder: Path) -> tuple[Any, Any] | None:
    """(ffi, lib) of an API-mode cffi extension of NAME.c, or None without cffi."""
    try:
        import cffi
    except ImportError:
        return None
    ctype = "float" if design.spec.codegen.scalar == "float" else "double"
    members = " ".join(
        f"{ctype if t == '_REAL' else t.replace('ctypes.c_', '').replace('ulong', 'unsigned long')} {n};" for n, t in state_fields() if "*" not in t
    )
    name = design.name
    ffi = cffi.FFI()
    ffi.cdef(
        f"typedef struct {name}_state {{ {ctype} xhat[{design.N}]; {members} }} {name}_state;"
        f"void {name}_init({name}_state *s, {ctype} y0); {ctype} {name}_step({name}_state *s, {ctype} y, const {ctype} r[]);"
    )
    module = f"_{name}_{ctype}_cffi"
    ffi.set_source(
        module, f'#include "{name}.h"', sources=[str(folder / f"{name}.c")], include_dirs=[str(folder)], extra_compile_args=["-O2", "-std=c99"], libraries=["m"]
    )
    built = ffi.compile(tmpdir=str(folder / "cffi"), verbose=False)
    spec = importlib.util.spec_from_file_location(module, built)
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    return ext.ffi, ext.lib


def per_call(design: Design, module: Any, folder: Path, y: np.ndarray, r: np.ndarray, sizes: Sizes) -> dict[str, float]:
    calls = sizes.calls
    ys, rows, arrays = y[:calls].tolist(), r[:calls].tolist(), list(r[:calls])
    out: dict[str, float] = {}
    ctrl = module.Controller(ys[0])

    def with_lists() -> None:
        step = ctrl.step
        for k in range(calls):
            step(ys[k], rows[k])

    def with_arrays() -> None:
        step = ctrl.step
        for k in range(calls):
            step(ys[k], arrays[k])

    out["a. Controller.step, r a list"] = _median_ns(with_lists, calls, sizes.rounds)
    out["b. Controller.step, r a numpy row"] = _median_ns(with_arrays, calls, sizes.rounds)
    bare, state, rbuf = ctrl._step, ctrl._ref, ctrl._r  # the argtypes-bound function of load()

    def bare_ctypes() -> None:
        for k in range(calls):
            rbuf[:] = rows[k]
            bare(state, ys[k], rbuf)

    out["c. bare ctypes call (argtypes)"] = _median_ns(bare_ctypes, calls, sizes.rounds)
    found = _cffi_step(design, folder)
    if found is not None:
        ffi, lib = found
        ctype = "float" if design.spec.codegen.scalar == "float" else "double"
        s, rc = ffi.new(f"{design.name}_state *"), ffi.new(f"{ctype}[{design.n + 1}]")
        lib_step = getattr(lib, f"{design.name}_step")
        getattr(lib, f"{design.name}_init")(s, ys[0])

        def cffi_api() -> None:
            for k in range(calls):
                rc[0 : design.n + 1] = rows[k]
                lib_step(s, ys[k], rc)

        out["d. cffi API mode"] = _median_ns(cffi_api, calls, sizes.rounds)
    else:
        out["d. cffi API mode"] = math.nan
    batch = module.Controller(ys[0])

    def c_alone() -> None:
        batch.reset(ys[0])
        batch.run(y[:calls], r[:calls])

    out["e. the C alone (one run call)"] = _median_ns(c_alone, calls, sizes.rounds)
    return out


def throughput(module: Any, y: np.ndarray, r: np.ndarray, samples: int, rounds: int) -> tuple[float, float]:
    """(median, best) steps/s of one Controller.run over ``samples`` samples."""
    ctrl = module.Controller(y[0])

    def one() -> None:
        ctrl.reset(y[0])
        ctrl.run(y[:samples], r[:samples])

    median, fastest = _timed(one, samples, rounds)
    return 1e9 / median, 1e9 / fastest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: the tables' shape only")
    args = parser.parse_args()
    sizes = SMOKE if args.smoke else FULL
    import platform

    print("# rftc Python binding" + (" (smoke sizes: numbers are not meaningful)" if args.smoke else ""))
    print(f"# machine : {report.cpu_model()}; Python {platform.python_version()}, numpy {np.__version__}")
    longest = max(sizes.samples)
    with tempfile.TemporaryDirectory(prefix="rftc-py-") as tmp:
        designs = {s: _design(s) for s in ("double", "float")}
        modules = {s: _module(d, Path(tmp) / s) for s, d in designs.items()}
        y, r = record(modules["double"], designs["double"], max(longest, sizes.calls))
        calls = {s: per_call(designs[s], modules[s], Path(tmp) / s, y, r, sizes) for s in designs}
        runs = {s: [throughput(modules[s], y, r, k, sizes.rounds) for k in sizes.samples] for s in designs}
    rows = []
    for label in calls["double"]:
        cells = [label]
        for s in designs:
            ns, c_only = calls[s][label], calls[s]["e. the C alone (one run call)"]
            cells += [report.fmt(ns), "" if label.startswith("e.") else report.fmt(ns - c_only)]
        rows.append(cells)
    report.table(
        f"1. one call per sample from Python, ns per call (median of {sizes.rounds} rounds of {sizes.calls} calls); overhead = the time minus e",
        ["way of calling", "double ns", "double overhead", "float ns", "float overhead"],
        rows,
    )
    report.table(
        f"2. Controller.run: steps/s, median and fastest of {sizes.rounds} rounds",
        ["samples K", *(f"{s} {w}" for s in designs for w in ("median", "fastest")), *(f"{s} ns/step (fastest)" for s in designs)],
        [
            [str(k), *(f"{runs[s][i][j]:.3g}" for s in designs for j in (0, 1)), *(report.fmt(1e9 / runs[s][i][1]) for s in designs)]
            for i, k in enumerate(sizes.samples)
        ],
    )
    print("\n## goals")
    median, fastest = runs["double"][-1]
    print(
        report.goal(
            f"Controller.run >= {GOAL_RUN:.0e} steps/s for the paper's design (double, K = {longest}, fastest round)",
            fastest >= GOAL_RUN,
            f"fastest {fastest:.3g}, median {median:.3g} steps/s (float: fastest {runs['float'][-1][1]:.3g}, median {runs['float'][-1][0]:.3g})",
        )
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
