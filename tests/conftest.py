from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper-manipulator.toml"


@pytest.fixture
def example_path() -> Path:
    return EXAMPLE
