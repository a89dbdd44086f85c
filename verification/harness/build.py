"""Compile a generated C folder with ``cc -O2 -std=c99 -shared -fPIC`` and load it (ctypes).

The C API (DESIGN.md §5, design ``paper``): ``paper_real``, ``PAPER_N/M/NX``,
``paper_state`` (members as ``rftc.designer.targets.c99.target.state_layout`` lists them; a
``codegen.tunable`` build, which the driver reports by ``rftc_np() > 0``, has more),
``paper_init``, ``paper_step``, ``paper_law``, ``paper_observe``, ``paper_run``. The struct is mirrored
by a ctypes Structure built from that layout and N at run time, and checked against
``sizeof`` from the compiler.
``build_library`` loads the library into this process: for C that rftc generated itself
(the experiments, the sweeps). ``rftc verify`` only compiles here (``compile_library``) and
runs the C in child processes (``c_child``), so C that crashes or hangs cannot take rftc
with it. The C's folders are searched for quoted includes only (``-iquote``).
Everything compiled goes into a temporary folder, never beside the sources. The plant's
C (CasADi's codegen, the costliest file to compile) is compiled once per plant model and
process into an object file that every library of that model links; ``start_plant_object``
starts that compile in the background, so that a caller can overlap it with other work; the
worker processes it forks meanwhile wait for the file (``background_cc``).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import tempfile
from pathlib import Path

from rftc.designer.design import Design
from rftc.designer.errors import CheckFailed, SpecError
from rftc.designer.targets.c99.target import state_layout
from rftc.designer.tunable import UNREPRESENTABLE
from rftc.verification.background_cc import BackgroundCompile, process_folder
from rftc.verification.cc import CC_FLAGS, find_compiler
from rftc.verification.harness.driver import DRIVER_BASENAME, Setup, driver_source, write_driver, write_plant_c
from rftc.verification.harness.files import write_tree
from rftc.verification.plants.model import PlantModel
from rftc.verification.reference.law import SCHEMES


def c_sources(c_dir: Path, prefix: str) -> Path:
    """The controller's ``<prefix>.c`` in ``c_dir``, or a SpecError naming what is missing."""
    for name in (f"{prefix}.h", f"{prefix}.c"):
        if not (c_dir / name).is_file():
            raise SpecError("--c-dir", f"must contain {prefix}.h and {prefix}.c", f"{c_dir} has no {name}")
    return c_dir / f"{prefix}.c"


def _compiler() -> str:
    cc = find_compiler()
    if cc is None:
        raise CheckFailed("no C compiler (cc) found on PATH")
    return cc


def _compile_error(stderr: str) -> CheckFailed:
    errors = [ln for ln in stderr.splitlines() if "error" in ln or "undefined reference" in ln] or stderr.splitlines() or ["(no output)"]
    return CheckFailed(f"C does not compile: {errors[0].strip()}")


def compile_shared(sources: list[Path], include: list[Path], out: Path, defines: tuple[str, ...] = ()) -> Path:
    """Run the C compiler; a failed compile is a CheckFailed with the first error line.

    ``include`` folders are searched for quoted includes only (``-iquote``)."""
    # -iquote, not -I: a folder is searched for #include "..." only, so a math.h beside the
    # C under test cannot stand in for the system's <math.h>. --no-undefined: a function the
    # driver calls and the C lacks (a --c-dir C that is not a codegen.tunable build) fails
    # here, with its name, instead of when ctypes loads the library
    cmd = [
        _compiler(),
        *CC_FLAGS,
        "-Wl,--no-undefined",
        *(f"-D{d}" for d in defines),
        *(f"-iquote{p}" for p in include),
        "-o",
        str(out),
        *map(str, sources),
        "-lm",
    ]
    returncode, stderr = run_compiler(cmd)
    if returncode != 0:
        raise _compile_error(stderr)
    return out


#: The longest one compile may take: the bundled designs compile in well under a second;
#: C that includes a FIFO or /dev/stdin would otherwise wait for ever (docs/limits.md).
COMPILE_SECONDS = 120.0


def run_compiler(cmd: list[str]) -> tuple[int, str]:
    """(exit status, stderr) of the compiler, stopped with its whole process group (the
    driver and cc1) after COMPILE_SECONDS: CheckFailed then, naming the limit."""
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, stderr = proc.communicate(timeout=COMPILE_SECONDS)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise CheckFailed(f"C does not compile within {COMPILE_SECONDS:g} s (does it include a FIFO or a device?); the compiler was stopped") from None
    return proc.returncode, stderr


class _PlantObject:
    """The plant's C of one model, compiled (or compiling) into ``folder/rftc_plant.o``:
    a worker forked while the compile runs waits for the file (``background_cc``)."""

    def __init__(self, model: PlantModel, folder: Path) -> None:
        self.folder = folder
        source = write_plant_c(model, folder)
        cmd = [_compiler(), *(f for f in CC_FLAGS if f != "-shared"), "-c", str(source)]  # an object, not a library
        self._compile = BackgroundCompile(cmd, folder / "rftc_plant.o", "the plant's C")

    def wait(self) -> Path:
        return self._compile.wait()


_PLANTS: dict[PlantModel, _PlantObject] = {}


def start_plant_object(model: PlantModel) -> None:
    """Start compiling the plant's C of ``model`` in the background (once per process)."""
    if model not in _PLANTS:
        folder = Path(tempfile.mkdtemp(prefix="plant-", dir=process_folder("rftc-plants-")))
        _PLANTS[model] = _PlantObject(model, folder)


def plant_object(model: PlantModel) -> tuple[Path, Path]:
    """(object file, folder of ``rftc_plant.h``) of ``model``'s plant, compiled once per process."""
    start_plant_object(model)
    try:
        return _PLANTS[model].wait(), _PLANTS[model].folder
    except CheckFailed:
        del _PLANTS[model]
        raise


#: The C types ``STATE_LAYOUT`` uses, in ctypes ("real" is the design's scalar type).
_CTYPES: dict[str, type[ctypes._SimpleCData]] = {"unsigned long": ctypes.c_ulong, "int": ctypes.c_int}


def state_type(nx: int, real: type[ctypes._SimpleCData], n: int = 0, np: int = 0) -> type[ctypes.Structure]:
    """ctypes mirror of ``NAME_state``, built member by member from the C99 target's layout;
    ``np`` > 0: a ``codegen.tunable`` build with ``np`` parameters (and plant order ``n``)."""
    sizes = {"NX": nx, "N": n, "NP": np}
    fields = []
    for f in state_layout(np > 0):
        base = real if f.ctype == "real" else _CTYPES[f.ctype]
        fields.append((f.name, base if f.length is None else base * f.count(sizes)))
    return type("State", (ctypes.Structure,), {"_fields_": fields})


class CLibrary:
    """A compiled controller (plus the driver, and the plant when asked for)."""

    def __init__(self, path: Path, prefix: str, plant: PlantModel | None, law_after_observe: bool = False, setup: Setup = ()) -> None:
        self.path, self.prefix, self.plant = path, prefix, plant
        self.law_after_observe = law_after_observe  # the driver records x̂ after the step
        self.setup = setup  # run-time settings applied after every init (codegen.tunable)
        self.lib = ctypes.CDLL(str(path))
        self.n, self.m, self.nx, self.np = (getattr(self.lib, f"rftc_{k}")() for k in ("n", "m", "nx", "np"))
        real_size = self.lib.rftc_real_size()
        self.real: type[ctypes._SimpleCData] = {8: ctypes.c_double, 4: ctypes.c_float}.get(real_size)  # type: ignore[assignment]
        if self.real is None:
            raise CheckFailed(f"{prefix}_real has an unsupported size of {real_size} bytes")
        self.State = state_type(self.nx, self.real, self.n, self.np)
        self.layout_ok = ctypes.sizeof(self.State) == self.lib.rftc_state_size()
        self._bind()
        status = self.lib.rftc_setup_status()
        if status == UNREPRESENTABLE:
            # a --set value whose gains the C's real type cannot hold: the input is at fault, not the C
            shown = ", ".join(f"{p} = {v!r}" for p, v in setup)
            raise SpecError(
                "--set", f"the gains at {shown} overflow or underflow the C's {self.real.__name__.removeprefix('c_')} (its set function refused them)"
            )
        if status:
            raise CheckFailed(f"{prefix}: a run-time setting was refused ({', '.join(f'{p} = {v!r}' for p, v in setup)}: code {status})")

    def _bind(self) -> None:
        real, state_p = self.real, ctypes.POINTER(self.State)
        rvec = ctypes.POINTER(real)
        self._init = self._fn("init", None, [state_p, real])
        self._step = self._fn("step", real, [state_p, real, rvec])
        self._law = self._fn("law", real, [state_p, rvec])
        self._observe = self._fn("observe", None, [state_p, real, real])
        self._run = self._fn("run", None, [state_p, ctypes.c_long, rvec, rvec, rvec])
        self._set = {p: self._fn(f"set_{p.replace('.', '_')}", ctypes.c_int, [state_p, real]) for p, _ in self.setup}

    def set(self, state: ctypes.Structure, parameter: str, value: float) -> int:
        """``<prefix>_set_<parameter>(state, value)``: 0, or the C's error code (gains kept)."""
        fn = self._set.get(parameter) or self._fn(f"set_{parameter.replace('.', '_')}", ctypes.c_int, [ctypes.POINTER(self.State), self.real])
        self._need(fn, f"set_{parameter.replace('.', '_')}")
        return int(fn(ctypes.byref(state), value))  # type: ignore[misc]

    def _fn(self, name: str, restype: object, argtypes: list[object]) -> ctypes._CFuncPtr | None:
        fn = getattr(self.lib, f"{self.prefix}_{name}", None)
        if fn is not None:
            fn.restype, fn.argtypes = restype, argtypes
        return fn

    def _need(self, fn: object, name: str) -> None:
        if fn is None:
            raise CheckFailed(f"{self.prefix}_{name} is missing from the C")
        if not self.layout_ok:
            raise CheckFailed(f"{self.prefix}_state does not have the documented layout (sizeof differs)")

    def _r(self, r: list[float]) -> ctypes.Array:
        return (self.real * (self.n + 1))(*r)

    def init(self, y0: float) -> ctypes.Structure:
        """A fresh state from ``<prefix>_init``."""
        self._need(self._init, "init")
        state = self.State()
        self._init(ctypes.byref(state), y0)
        for parameter, value in self.setup:
            self.set(state, parameter, value)
        return state

    def step(self, state: ctypes.Structure, y: float, r: list[float]) -> float:
        self._need(self._step, "step")
        return float(self._step(ctypes.byref(state), y, self._r(r)))

    def law(self, state: ctypes.Structure, r: list[float]) -> float:
        self._need(self._law, "law")
        return float(self._law(ctypes.byref(state), self._r(r)))

    def observe(self, state: ctypes.Structure, y: float, u: float) -> None:
        self._need(self._observe, "observe")
        self._observe(ctypes.byref(state), y, u)

    def run(self, state: ctypes.Structure, y: list[float], r: list[list[float]]) -> list[float]:
        """K samples in one ``<prefix>_run`` call; r is K rows of n + 1."""
        self._need(self._run, "run")
        samples = len(y)
        flat = [v for row in r for v in row]
        if len(flat) != samples * (self.n + 1):
            raise ValueError(f"run: r must be {samples} rows of {self.n + 1}")
        u = (self.real * samples)()
        self._run(ctypes.byref(state), samples, (self.real * samples)(*y), (self.real * len(flat))(*flat), u)
        return [float(v) for v in u]


def compile_library(
    c_dir: Path,
    prefix: str,
    work: Path,
    plant: PlantModel | None = None,
    defines: tuple[str, ...] = (),
    law_after_observe: bool = False,
    setup: Setup = (),
) -> Path:
    """Compile ``c_dir/<prefix>.c`` with the driver (and ``plant``) into ``work/lib<prefix>.so``.

    ``law_after_observe``: the design's scheme takes the current sample order, so the
    driver records the estimate after each step (:func:`law_after_observe`).
    ``setup``: (parameter, value) pairs of a ``codegen.tunable`` build, set after every
    init, in the driver's loops and in :meth:`CLibrary.init` (a refused value: CheckFailed).
    Nothing is loaded: :func:`build_library` loads into this process,
    ``rftc.verification.harness.child`` only ever in child processes.
    """
    source = c_sources(c_dir, prefix)
    if plant is None:
        extra, include, defs = write_driver(prefix, None, work, setup), [c_dir, work], defines
    else:
        obj, plant_dir = plant_object(plant)
        driver = write_tree(work, {f"{DRIVER_BASENAME}.c": driver_source(prefix, plant, setup)})
        extra, include, defs = [*driver, obj], [c_dir, work, plant_dir], (*defines, "RFTC_WITH_PLANT")
    if law_after_observe:
        defs = (*defs, "RFTC_LAW_AFTER_OBSERVE")
    return compile_shared([source, *extra], include, work / f"lib{prefix}.so", defs)


def build_library(
    c_dir: Path, prefix: str, plant: PlantModel | None = None, defines: tuple[str, ...] = (), law_after_observe: bool = False, setup: Setup = ()
) -> CLibrary:
    """Compile (:func:`compile_library`) and load into this process: for C that rftc
    generated itself. C a user hands to ``rftc verify`` runs in ``c_child`` instead.

    The shared object is written to a fresh temporary folder that is removed once the
    library is loaded (Linux keeps the mapping alive).
    """
    with tempfile.TemporaryDirectory(prefix="rftc-c-") as tmp:
        out = compile_library(c_dir, prefix, Path(tmp), plant, defines, law_after_observe, setup)
        return CLibrary(out, prefix, plant, law_after_observe, setup)


def law_after_observe(design: Design) -> bool:
    """Whether ``design``'s scheme takes the current sample order, as the reference has it."""
    return SCHEMES[design.spec.codegen.scheme].law_after_observe
