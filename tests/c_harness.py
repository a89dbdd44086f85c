"""Compile generated C in a temporary folder and call it through ctypes (tests only)."""

from __future__ import annotations

import ctypes
import subprocess
from dataclasses import dataclass
from pathlib import Path

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design
from rftc.designer.targets.c99.target import STRICT_CFLAGS
from rftc.verification.harness.build import state_type
from rftc.verification.harness.files import write_tree

STRICT = list(STRICT_CFLAGS)


def write(design: Design, folder: Path) -> Path:
    write_tree(folder, generate_files(design))
    return folder


def run(cmd: list[str], cwd: Path | None = None) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout + proc.stderr


@dataclass
class Controller:
    """A generated controller loaded as a shared library."""

    lib: ctypes.CDLL
    name: str
    n: int
    nx: int
    real: type

    def __post_init__(self) -> None:
        self.State = state_type(self.nx, self.real)
        ref = ctypes.POINTER(self.State)
        r_arr = ctypes.POINTER(self.real)
        # getattr caches the function object; lib[name] would hand out a fresh one each time
        self._init = getattr(self.lib, f"{self.name}_init")
        self._init.argtypes = [ref, self.real]
        self._step = getattr(self.lib, f"{self.name}_step")
        self._step.argtypes = [ref, self.real, r_arr]
        self._step.restype = self.real
        self._law = getattr(self.lib, f"{self.name}_law")
        self._law.argtypes = [ref, r_arr]
        self._law.restype = self.real

    def new_state(self, xhat: list[float], u: float = 0.0):
        state = self.State()
        for i, v in enumerate(xhat):
            state.xhat[i] = v
        state.u = u
        return state

    def init(self, state, y0: float) -> None:
        self._init(ctypes.byref(state), y0)

    def step(self, state, y: float, r: list[float]) -> float:
        return self._step(ctypes.byref(state), y, (self.real * (self.n + 1))(*r))

    def law(self, state, r: list[float]) -> float:
        return self._law(ctypes.byref(state), (self.real * (self.n + 1))(*r))


def build_shared(design: Design, folder: Path, extra: list[str] | None = None) -> Controller:
    write(design, folder)
    lib = folder / f"lib{design.name}.so"
    run(["gcc", *STRICT, "-fPIC", "-shared", *(extra or []), f"{design.name}.c", "-o", str(lib), "-lm"], cwd=folder)
    real = ctypes.c_float if design.spec.codegen.scalar == "float" else ctypes.c_double
    return Controller(ctypes.CDLL(str(lib)), design.name, design.n, design.N, real)
