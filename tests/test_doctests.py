"""The Examples sections of the public entry points run as doctests (numpydoc style)."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Modules whose docstrings carry runnable examples; every one must hold at least one.
MODULES = [
    "rftc.pipeline",
    "rftc.designer.codegen",
    "rftc.designer.schemes",
    "rftc.designer.targets",
    "rftc.designer.targets.c99.target",
    "rftc.designer.targets.c99.printer",
]


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name, monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples name examples/paper-manipulator.toml
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
