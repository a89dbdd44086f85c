"""The fast tier (``pytest -m "not slow"``) still runs every planted fault: each mutation of
tests/mutants.py (J = 1: wrong C, implicit-step faults, C that takes its process down) and
of tests/joint_mutants.py (J = 2) is the parameter of a test the tier collects.

Read from pytest's own collection of the files that plant them, in one child pytest
(tests/tier_probe.py prints each test's tier), so a ``slow`` mark on a fault test (or a
parameter of it) fails this test.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

from joint_mutants import FAULTS
from mutants import CRASHES, IMPLICIT_MUTATIONS, MUTATIONS

ROOT = Path(__file__).resolve().parents[1]
PLANTING = ["tests/test_verify_command.py", "tests/test_verify_orders.py", "tests/test_verify_isolation.py", "tests/test_joints_c.py"]


@functools.cache
def _tiers() -> dict[str, list[str]]:
    """{"fast": node ids, "slow": node ids} of PLANTING, from one child collection."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-n", "0", "-p", "no:cacheprovider", "-p", "tier_probe", *PLANTING],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    tiers: dict[str, list[str]] = {"fast": [], "slow": []}
    for line in done.stdout.splitlines():
        if line.startswith("TIER "):
            _, tier, node = line.split(" ", 2)
            tiers[tier].append(node)
    return tiers


def _collected(marker: str) -> list[str]:
    """The node ids ``-m marker`` selects, for the two markers these tests ask for."""
    return _tiers()[{"not slow": "fast", "slow": "slow"}[marker]]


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
    """One test, so that the one child collection serves both checks on whichever xdist
    worker runs it; the second check shows the first can fail: the slow tier alone holds
    none of the paper design's faults."""
    missing = {what: names for what, names in _faults_met(_collected("not slow")).items() if names}
    assert not missing, f"the fast tier leaves these planted faults out: {missing}"
    # the check can fail: it sees a fault left out
    missing = _faults_met(_collected("slow"))
    assert missing["mutants.MUTATIONS (paper design)"] == set(MUTATIONS)
