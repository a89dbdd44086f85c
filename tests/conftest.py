from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parents[1]

# Hypothesis fails an example that takes over 200 ms of wall-clock time by default: a limit a
# busy machine breaks (issue 25 item 7). No deadline for any property test; a hang is caught
# by tests/hang_guard.py.
settings.register_profile("rftc", deadline=None)
settings.load_profile("rftc")
EXAMPLE = ROOT / "examples" / "paper-manipulator.toml"


@pytest.fixture
def example_path() -> Path:
    return EXAMPLE


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite generated/ from the bundled example specs instead of comparing with it",
    )


@pytest.fixture
def update_golden(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--update-golden"))


def shared_folder(tmp_path_factory: pytest.TempPathFactory, name: str, make: Callable[[Path], None]) -> Path:
    """A folder that ``make`` fills once per test session and every xdist worker reads.

    Under xdist the workers' temporary folders share a parent made for this session alone;
    the first worker to take the lock there makes the folder, the others wait and reuse it.
    Without xdist it is made in this session's own temporary folder. Only for fixtures whose
    tests read the folder and never change it.
    """
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        folder = tmp_path_factory.mktemp(name)
        make(folder)
        return folder
    root = tmp_path_factory.getbasetemp().parent
    folder, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not done.exists():
            shutil.rmtree(folder, ignore_errors=True)  # what a failed attempt left
            folder.mkdir()
            make(folder)
            done.touch()
    return folder


def _build_example(folder: Path) -> None:
    from rftc.cli import main

    assert main(["build", str(EXAMPLE), "-o", str(folder / "out")]) == 0


@pytest.fixture(scope="session")
def example_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One ``rftc build`` of the bundled example (its default options) per session,
    whichever worker asks first; read by tests/test_report.py and tests/test_build_options.py."""
    return shared_folder(tmp_path_factory, "example-build", _build_example) / "out"
