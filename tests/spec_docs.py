"""Spec documents for tests: the bundled example as a dict, and a writer."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import tomli_w

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"


def example_doc() -> dict:
    return copy.deepcopy(tomllib.loads(EXAMPLE.read_text()))


def minimal_doc(n: int = 2, m: int = 3) -> dict:
    """A valid spec of any order, with all poles at -10 (observer at -40)."""
    N = n + m
    return {
        "name": "t",
        "plant": {"order": n, "input_gain": 1},
        "disturbance": {"order": m},
        "controller": {"rho": "9/10", "poles": {"bandwidth": 10}},
        "observer": {"iota": f"-2/{2 * N + 1}", "poles": {"bandwidth": 40}},
        "sampling": {"period": "1e-3"},
    }


def write(doc: dict, path: Path) -> Path:
    path.write_text(tomli_w.dumps(doc))
    return path
