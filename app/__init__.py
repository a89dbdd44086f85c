"""rftc: exact design, C generation and verification of robust finite-time output feedback.

The public API (python-control style: plain functions over frozen values). Names load
their modules on first use, so ``import rftc`` costs nothing until one is called.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

_EXPORTS = {
    "CheckFailed": "rftc.designer.errors",
    "RftcError": "rftc.designer.errors",
    "SpecError": "rftc.designer.errors",
    "Design": "rftc.designer.design",
    "derive": "rftc.designer.design",
    "Spec": "rftc.designer.spec",
    "load_spec": "rftc.designer.spec",
    "parse_spec": "rftc.designer.spec",
    "generate": "rftc.pipeline",
    "verify": "rftc.pipeline",
    "certified_design": "rftc.api",
    "write_files": "rftc.output",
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


#: API functions named like a module of the package (``rftc.sweep`` the engine, ``rftc.tune``
#: the tuner): importing the module puts it where the function was (the import system sets
#: the package's attribute), so the module is made callable as the function.
_COMMAND_MODULES = ("sweep", "tune")


class _CallableModule(types.ModuleType):
    """``rftc.sweep(...)`` once ``rftc.sweep`` the module is imported: the API's function."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        api = importlib.import_module("rftc.api")
        return getattr(api, self.__name__.rpartition(".")[2])(*args, **kwargs)


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value: Any) -> None:
        if name in _COMMAND_MODULES and type(value) is types.ModuleType:
            value.__class__ = _CallableModule
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
for _name in _COMMAND_MODULES:  # already imported (an import of the package after its submodule)
    if f"{__name__}.{_name}" in sys.modules:
        setattr(sys.modules[__name__], _name, sys.modules[f"{__name__}.{_name}"])
