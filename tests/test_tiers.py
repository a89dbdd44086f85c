"""The fast tier (``pytest -m "not slow"``) still runs every planted fault: each mutation of
tests/mutants.py (J = 1: wrong C, implicit-step faults, C that takes its process down) and
of tests/joint_mutants.py (J = 2) is the parameter of a test the tier collects.

Read from pytest's own collection of the files that plant them, in a child pytest, so a
``slow`` mark on a fault test (or a parameter of it) fails this test.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from joint_mutants import FAULTS
from mutants import CRASHES, IMPLICIT_MUTATIONS, MUTATIONS

ROOT = Path(__file__).resolve().parents[1]
PLANTING = ["tests/test_verify_command.py", "tests/test_verify_orders.py", "tests/test_verify_isolation.py", "tests/test_joints_c.py"]


def _collected(marker: str) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0", "-p", "no:cacheprovider", "-m", marker, *PLANTING],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return [line for line in done.stdout.splitlines() if "::" in line]


def _faults_met(ids: list[str]) -> dict[str, set[str]]:
    def met(names, test: str) -> set[str]:
        return {name for name in names if any(f"::{test}[" in i and name in i for i in ids)}

    return {
        "mutants.MUTATIONS (paper design)": set(MUTATIONS) - met(MUTATIONS, "test_a_planted_fault_fails_verify"),
        "mutants.MUTATIONS (chain, round-off widened)": set(MUTATIONS) - met(MUTATIONS, "test_a_planted_fault_fails_verify_on_the_chain"),
        "mutants.IMPLICIT_MUTATIONS": set(IMPLICIT_MUTATIONS) - met(IMPLICIT_MUTATIONS, "test_a_planted_fault_in_the_implicit_step_fails_verify"),
        "mutants.CRASHES": set(CRASHES) - met(CRASHES, "test_c_that_takes_its_process_down_is_exit_1_with_one_line"),
        "joint_mutants.FAULTS": set(FAULTS) - met(FAULTS, "test_planted_faults_fail_the_replay"),
    }


def test_the_fast_tier_plants_every_fault_for_one_and_two_joints():
    missing = {what: names for what, names in _faults_met(_collected("not slow")).items() if names}
    assert not missing, f"the fast tier leaves these planted faults out: {missing}"


def test_the_check_sees_a_fault_left_out():
    """The check can fail: the slow tier alone holds none of the paper design's faults."""
    missing = _faults_met(_collected("slow"))
    assert missing["mutants.MUTATIONS (paper design)"] == set(MUTATIONS)
