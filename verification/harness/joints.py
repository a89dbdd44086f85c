"""Compile and call a multi-joint controller's C (``templates/c99/joints.*.jinja``) through ctypes.

The state is mirrored member by member (``c99_joints.joints_state_layout``) and
its size checked against the compiler's ``sizeof``; arrays go in and out as numpy.
"""

from __future__ import annotations

import contextlib
import ctypes
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from rftc.designer.errors import CheckFailed
from rftc.designer.joints import JointsDesign
from rftc.designer.targets.c99.joints import joints_state_layout, state_sizes
from rftc.verification.harness.build import compile_shared

_SIZEOF = (
    "unsigned long {name}_sizeof_state(void) {{ return (unsigned long)sizeof({name}_state); }}\n"
    "long {name}_orders_(int i) {{ return i == 0 ? {upper}_J : i == 1 ? {upper}_N : {upper}_NX; }}\n"
)


class JointsLibrary:
    """One compiled multi-joint controller."""

    def __init__(self, path: Path, design: JointsDesign, strict: bool = True, setup: tuple[tuple[str, float], ...] = ()) -> None:
        """Load ``path``; ``strict``: a state layout other than the documented one raises (else ``layout_ok``);
        ``setup``: (setter, value) pairs of a ``codegen.tunable`` C (``arm_set_j1_observer_bandwidth``), made after every init."""
        self.design, self.setup = design, setup
        self.J, self.n = design.J, design.n
        self.nx = sum(d.N for d in design.joints)
        self.real = ctypes.c_float if design.joints[0].spec.codegen.scalar == "float" else ctypes.c_double
        self.dtype = np.float32 if self.real is ctypes.c_float else np.float64
        self.lib = ctypes.CDLL(str(path))
        name = design.name
        kinds = {"real": self.real, "unsigned long": ctypes.c_ulong, "int": ctypes.c_int}
        sizes = state_sizes(design)
        fields = [(f.name, kinds[f.ctype] * f.count(sizes) if f.length else kinds[f.ctype]) for f in joints_state_layout(design)]
        self.State = type("JointsState", (ctypes.Structure,), {"_fields_": fields})
        sizeof = self.lib[f"{name}_sizeof_state"]
        sizeof.restype = ctypes.c_ulong
        self.layout_ok = sizeof() == ctypes.sizeof(self.State)
        if not self.layout_ok and strict:
            raise CheckFailed(f"{name}_state: sizeof {sizeof()} in C, {ctypes.sizeof(self.State)} in the ctypes mirror")
        orders = self.lib[f"{name}_orders_"]
        orders.restype, orders.argtypes = ctypes.c_long, [ctypes.c_int]
        self.c_orders = (orders(0), orders(1), orders(2))  # J, n, NX as the C's header has them
        ptr = ctypes.POINTER(self.real)
        self._init = self._fn("init", [ctypes.c_void_p, ptr])
        self._step = self._fn("step", [ctypes.c_void_p, ptr, ptr, ptr])
        self._law = self._fn("law", [ctypes.c_void_p, ptr, ptr, ptr])
        self._observe = self._fn("observe", [ctypes.c_void_p, ptr, ptr])
        self._inertia = self._fn("inertia", [ptr, ptr])
        self._run = self._fn("run", [ctypes.c_void_p, ctypes.c_long, ptr, ptr, ptr])

    def _fn(self, what: str, argtypes: list[object]) -> ctypes._CFuncPtr:
        fn = self.lib[f"{self.design.name}_{what}"]
        fn.restype = None
        fn.argtypes = argtypes
        return fn

    def _in(self, a: object) -> ctypes._Pointer:
        # the pointer keeps a reference to the array (numpy's data_as), so it outlives the call
        arr = np.ascontiguousarray(a, dtype=self.dtype)
        return arr.ctypes.data_as(ctypes.POINTER(self.real))

    def init(self, y0: np.ndarray) -> ctypes.Structure:
        s = self.State()
        self._init(ctypes.byref(s), self._in(y0))
        for setter, value in self.setup:
            fn = self.lib[setter]
            fn.restype, fn.argtypes = ctypes.c_int, [ctypes.c_void_p, self.real]
            if fn(ctypes.byref(s), value):
                raise CheckFailed(f"{setter}({value!r}) refused the value (code {fn(ctypes.byref(s), value)}): the gains are kept")
        return s

    def step(self, s: ctypes.Structure, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """r: J×(n+1) (joint j's r, r', …, r^(n) in row j); returns the applied τ."""
        tau = np.zeros(self.J, dtype=self.dtype)
        self._step(ctypes.byref(s), self._in(y), self._in(r), tau.ctypes.data_as(ctypes.POINTER(self.real)))
        return tau

    def law(self, s: ctypes.Structure, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        tau = np.zeros(self.J, dtype=self.dtype)
        self._law(ctypes.byref(s), self._in(y), self._in(r), tau.ctypes.data_as(ctypes.POINTER(self.real)))
        return tau

    def observe(self, s: ctypes.Structure, y: np.ndarray, tau: np.ndarray) -> None:
        self._observe(ctypes.byref(s), self._in(y), self._in(tau))

    def inertia(self, q: np.ndarray) -> np.ndarray:
        m = np.zeros(self.J * self.J, dtype=self.dtype)
        self._inertia(self._in(q), m.ctypes.data_as(ctypes.POINTER(self.real)))
        return m.reshape(self.J, self.J)

    def run(self, s: ctypes.Structure, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """K samples: y K×J, r K×J×(n+1) -> τ K×J."""
        k = np.shape(y)[0]
        tau = np.zeros((k, self.J), dtype=self.dtype)
        self._run(ctypes.byref(s), k, self._in(y), self._in(r), tau.ctypes.data_as(ctypes.POINTER(self.real)))
        return tau

    def xhat(self, s: ctypes.Structure) -> np.ndarray:
        return np.array(s.xhat[:], dtype=float)


@contextlib.contextmanager
def controller_folder(files: dict[str, str], design: JointsDesign, folder: Path | None, prefix: str) -> Iterator[Path]:
    """The controller's ``NAME.h`` and ``NAME.c`` from ``files``, written into ``folder``
    (kept) when given, else into a temporary folder (``prefix``) removed on leaving."""
    with contextlib.ExitStack() as stack:
        root = Path(folder) if folder is not None else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix=prefix)))
        root.mkdir(parents=True, exist_ok=True)
        for fname in (f"{design.name}.h", f"{design.name}.c"):
            (root / fname).write_text(files[fname])
        yield root


def compile_joints_library(files: dict[str, str], design: JointsDesign, folder: Path) -> Path:
    """Write ``files`` (the generated C, possibly with a planted fault) into ``folder`` and
    compile the shared object, without loading it (``rftc verify`` loads it in children)."""
    with controller_folder(files, design, folder, "rftc-joints-") as root:
        name = design.name
        extra = root / f"{name}_sizeof.c"
        extra.write_text(f'#include "{name}.h"\n' + _SIZEOF.format(name=name, upper=name.upper()))
        return compile_shared([root / f"{name}.c", extra], [root], root / f"lib{name}.so")


def build_joints_library(files: dict[str, str], design: JointsDesign, folder: Path | None = None, setup: tuple[tuple[str, float], ...] = ()) -> JointsLibrary:
    """Write ``files``, compile, load; in ``folder`` when given (kept), else in a temporary
    folder removed once the library is loaded (a loaded library outlives its file)."""
    with controller_folder(files, design, folder, "rftc-joints-") as root:
        return JointsLibrary(compile_joints_library(files, design, root), design, setup=setup)
