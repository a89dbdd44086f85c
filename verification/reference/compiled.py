"""The reference loop's one-sample step, CasADi's own C of it, compiled: the same values, faster.

``loop_step.loop_step`` is a flat SX function; CasADi's SX virtual machine evaluates
its instruction list one operation at a time. ``casadi.CodeGenerator`` prints that same
instruction list as C, one statement per operation in the same order, calling the same libm
functions, so compiled without contraction into fused multiply-adds (``-ffp-contract=off``)
and without fast-math, it computes every value bit for bit as the VM does (tests compare
whole runs of every plant kind, scheme and sensor) at about 4x the speed. A small driver
loops over the samples. The loop is still CasADi's: nothing here is rftc's generated C.

Compiles cost ~0.2 s per (plant model, controller structure) and are done once per process
(``compiled_loop``); ``start_compiles`` starts them in the background so that a caller can
overlap them with other work; workers it forks meanwhile wait for the compiled file.
Without a C compiler, or with ``RFTC_REFERENCE=vm``, ``compiled_loop`` returns None and the
reference runs on the VM as before.
"""

from __future__ import annotations

import ctypes
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import casadi as ca
import numpy as np

from rftc.designer.errors import CheckFailed
from rftc.verification.background_cc import BackgroundCompile, process_folder
from rftc.verification.cc import CC_FLAGS, find_compiler
from rftc.verification.plants.model import PlantModel
from rftc.verification.reference.law import ControllerStructure
from rftc.verification.reference.step import loop_step

ENGINE_ENV = "RFTC_REFERENCE"  # "vm": evaluate the reference on CasADi's VM (the slow path, for cross-checks)
STEP = "loop_step"
# -ffp-contract=off: a fused multiply-add rounds once where the VM rounds twice
FLAGS = (*CC_FLAGS, "-ffp-contract=off")

_DRIVER = """\
#include <string.h>
#include "{step}.h"

/* The loop over samples: z_{{k+1}}, out_k = step(z_k, sig_k, pp, pc). */
int rftc_ref_run(long samples, casadi_real *z, casadi_real *z_next, const casadi_real *sig,
                 const casadi_real *pp, const casadi_real *pc, casadi_real *out, casadi_int *iw, casadi_real *w) {{
    const casadi_real *arg[{sz_arg}] = {{0}};
    casadi_real *res[{sz_res}] = {{0}};
    long k;
    for (k = 0; k < samples; ++k) {{
        int status;
        arg[0] = z; arg[1] = sig + k * {ns}; arg[2] = pp; arg[3] = pc;
        res[0] = z_next; res[1] = out + k * {no};
        status = {step}(arg, res, iw, w, 0);
        if (status) return status;
        memcpy(z, z_next, {nz} * sizeof *z);
    }}
    return 0;
}}
"""

_P = ctypes.POINTER(ctypes.c_double)


class CompiledLoop:
    """The compiled step of one structure, loaded; ``run`` advances the loop over samples."""

    def __init__(self, step: ca.Function, library: Path) -> None:
        self.nz, self.ns, self.no = step.size1_in(0), step.size1_in(1), step.size1_out(1)
        self._iw = np.zeros(max(1, step.sz_iw()), dtype=np.int64)  # casadi_int is long long
        self._w = np.zeros(max(1, step.sz_w()))
        self._lib = ctypes.CDLL(str(library))  # the mapping outlives the file
        self._run = self._lib.rftc_ref_run
        self._run.restype = ctypes.c_int

    def run(self, z: np.ndarray, sig: np.ndarray, pp: np.ndarray, pc: np.ndarray, out: np.ndarray) -> None:
        """Advance ``z`` (nz,) in place over the samples of ``sig`` (K·ns,), writing (K·no,) into ``out``."""
        samples = sig.size // self.ns
        assert z.size == self.nz and sig.size == samples * self.ns and out.size == samples * self.no
        z_next = np.empty_like(z)
        status = self._run(
            ctypes.c_long(samples),
            z.ctypes.data_as(_P),
            z_next.ctypes.data_as(_P),
            sig.ctypes.data_as(_P),
            pp.ctypes.data_as(_P),
            pc.ctypes.data_as(_P),
            out.ctypes.data_as(_P),
            self._iw.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)),
            self._w.ctypes.data_as(_P),
        )
        if status != 0:
            raise RuntimeError(f"the compiled reference step failed (status {status})")


LoopKey = tuple[PlantModel, ControllerStructure]  # what one compiled step depends on


class _Compile:
    """One structure's C, written and compiling into ``folder`` (``background_cc``: a
    worker forked meanwhile waits for the file)."""

    def __init__(self, step: ca.Function, folder: Path, cc: str) -> None:
        self.step = step
        gen = ca.CodeGenerator(f"{STEP}.c", {"with_header": True})
        gen.add(step)
        gen.generate(f"{folder}/")
        driver = folder / "rftc_ref_driver.c"
        sizes = {"sz_arg": max(4, step.sz_arg()), "sz_res": max(2, step.sz_res())}
        driver.write_text(_DRIVER.format(step=STEP, ns=step.size1_in(1), no=step.size1_out(1), nz=step.size1_in(0), **sizes))
        cmd = [cc, *FLAGS, str(folder / f"{STEP}.c"), str(driver), "-lm"]
        self._compile = BackgroundCompile(cmd, folder / "librftc_ref.so", "CasADi's C of the reference step")
        self.loaded: CompiledLoop | None = None

    def wait(self) -> CompiledLoop:
        if self.loaded is None:
            self.loaded = CompiledLoop(self.step, self._compile.wait())
        return self.loaded


_COMPILES: dict[LoopKey, _Compile] = {}


def _enabled() -> str | None:
    """The C compiler to use, or None when the reference must run on the VM."""
    if os.environ.get(ENGINE_ENV, "").strip().lower() == "vm":
        return None
    return find_compiler()


def start_compiles(keys: Iterable[LoopKey]) -> None:
    """Start compiling the step of each (plant model, controller structure) in the background."""
    cc = _enabled()
    if cc is None:
        return
    for key in keys:
        if key not in _COMPILES:
            _COMPILES[key] = _Compile(loop_step(*key), Path(tempfile.mkdtemp(dir=process_folder("rftc-reference-"))), cc)


#: Samples from which a first run compiles rather than use the VM: a compile (~0.2 s) costs
#: what the VM spends over ~2e5 samples more than the compiled loop (7.6e5 against 2.3e6 per s).
COMPILE_FROM = 200_000
_VM_RUNS: set[LoopKey] = set()  # structures this process ran once on the VM


def compiled_loop(model: PlantModel, structure: ControllerStructure, samples: int | None = None) -> CompiledLoop | None:
    """The loaded compiled step of this structure, or None: run it on the VM.

    A structure is compiled once per process: when :func:`start_compiles` named it, on its
    second run, or on a first run of at least COMPILE_FROM ``samples`` (None: compile now).
    A single short run (``rftc verify``'s one per design) stays on the VM, where it is cheaper.
    """
    if _enabled() is None:
        return None
    key = (model, structure)
    if key not in _COMPILES and samples is not None and samples < COMPILE_FROM and key not in _VM_RUNS:
        _VM_RUNS.add(key)
        return None
    start_compiles([key])
    try:
        return _COMPILES[key].wait()
    except CheckFailed:
        del _COMPILES[key]
        raise
