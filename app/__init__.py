"""rftc: exact design, C generation and verification of robust finite-time output feedback.

The public API (python-control style: plain functions over frozen values). Names load
their modules on first use, so ``import rftc`` costs nothing until one is called.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "CheckFailed": "rftc.designer.errors",
    "RftcError": "rftc.designer.errors",
    "SpecError": "rftc.designer.errors",
    "Design": "rftc.designer.design",
    "derive": "rftc.designer.design",
    "Spec": "rftc.designer.spec.model",
    "load_spec": "rftc.designer.spec.model",
    "parse_spec": "rftc.designer.spec.model",
    "generate": "rftc.pipeline",
    "verify": "rftc.pipeline",
    "certified_design": "rftc.api",
    "write_files": "rftc.output.writer",
    "build": "rftc.api",
    "report": "rftc.api",
    "simulate": "rftc.api",
    "sweep": "rftc.api",
    "tune": "rftc.api",
    "read_traces": "rftc.api",
    "linear_baseline": "rftc.api",
    "linear_plant": "rftc.api",
    "linearised_loop": "rftc.api",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'rftc' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return __all__
