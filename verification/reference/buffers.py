"""Evaluate a CasADi function on numpy memory without copying (``Function.buffer()``).

A plain call converts every argument to a DM and every result back to numpy, which for a
60 000-sample run costs as much as the evaluation itself. A buffer binds the function's
inputs and outputs to caller-owned float64 memory and evaluates in place.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np


class ZeroCopy:
    """``fn`` evaluated on 1-D float64 arrays that the caller owns (each exactly ``nnz`` long).

    The arrays are bound by address, so they must stay alive and unmoved while the call
    runs; rebinding for every call (a slice per block) costs microseconds.
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self._buf, self._eval = fn.buffer()

    def __call__(self, args: Sequence[np.ndarray], res: Sequence[np.ndarray]) -> None:
        for i, a in enumerate(args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(res):
            self._buf.set_res(i, memoryview(r))
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"CasADi function {self.fn.name()} failed (status {self._buf.ret()})")


def flat(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float64 1-D array (a view when it already is one)."""
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)
