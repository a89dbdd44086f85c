"""``rftc verify`` of a multi-joint design runs the single joint's checks (issue 22, item 1;
issue 27, "the arm's verify passes C that is wrong"): the bundled arm's C passes every one,
and each planted fault, the single joint's and the arm's own, fails a check or is one
CheckFailed naming the check that ran the planted code. Before, the arm's verify ran three
numbers (replay and closed loop) and passed a segfaulting ``arm_run``, a NULL write in
``arm_law`` and fault paths returning 1e30.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from joint_mutants import CRASHES, FAULTS, SINGLE_JOINT_FAULTS

from rftc.designer.codegen import generate_files
from rftc.designer.errors import CheckFailed
from rftc.pipeline import certified_any, verify
from rftc.verification.checks import verify as checks
from rftc.verification.checks.verify import verify_joints_design
from rftc.verification.experiments import CLOSED_LOOP_S, ideal_plant, rig_references

ARM = Path(__file__).resolve().parents[1] / "examples" / "two-link-arm.toml"
#: the checks that must be there, by name (the single joint's that have a meaning for J joints)
CHECKS = {
    "reference closed loop tracks q_r",
    "C orders J, n, NX match the design",
    "replay tau, one sample",
    "replay x^, one sample",
    "replay free-running tau, x^",
    "closed loop max|q_C - q_ref|",
    "closed loop error band",
    "init: x^ = (y0_j, 0, ...), tau = 0",
    "M0(q) = the reference's",
    "law + observe = step",
    "run = K steps",
    "non-finite y or r: hold, last tau, flag",
    "NaN in x^: restart from y, flag",
    "x^ overflowing in the step: restart, flag",
}
#: the rows of the default innovation limit (one span of the arm's encoders, 2π rad, per
#: joint): verify plants an outlier on each joint and ten in a row
OUTLIER_CHECKS = {
    *(f"innovation limit of joint {j} never fires on the clean run" for j in (0, 1)),
    *(f"outlier on joint {j}: y_{j} := x^_0, fault 3" for j in (0, 1)),
    *(f"10 outliers in a row on joint {j}: restart" for j in (0, 1)),
}


@pytest.fixture(scope="module", autouse=True)
def one_reference_closed_loop_per_design():
    """Every test here verifies C against the same reference closed loop: the reference's
    controller on the rig's arm over the same references (``checks.reference_arm_loop``,
    about 4.6 s of CPU, 40 % of one verify), which never sees the C under test. It runs
    once per design and process here, and every verify compares its C's runs (closed loop,
    replays, API) with that one, unchanged; what reads the C is not cached. Keyed by the
    design, the initial estimate, the plant, the references, Ts and the loads, so a run
    the cache has not seen is computed."""
    runs: dict[tuple, object] = {}
    real_stepper, real_loop = checks.reference_stepper, checks.reference_arm_loop

    def stepper(ref, q0):
        step = real_stepper(ref, q0)
        step.rftc_key = (ref.design, np.asarray(q0).tobytes())  # what the fresh stepper starts from
        return step

    def loop(step, plant, r, ts, loads=None):
        key = (step.rftc_key, plant, r.shape, r.tobytes(), ts, None if loads is None else loads.tobytes())
        if key not in runs:
            runs[key] = real_loop(step, plant, r, ts, loads)
        return runs[key]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(checks, "reference_stepper", stepper)
        mp.setattr(checks, "reference_arm_loop", loop)
        yield


@lru_cache(maxsize=1)
def _setup():
    design = certified_any(str(ARM))
    samples = 2 * round(CLOSED_LOOP_S / float(design.spec.ts))
    return design, rig_references(design, samples), ideal_plant(design)


def _verify(mutate=None):
    design, r, plant = _setup()
    files = dict(generate_files(design))
    if mutate is not None:
        before = files["arm.c"]
        files["arm.c"] = mutate(before, design.spec.inertia.kind)
        assert files["arm.c"] != before
    return verify_joints_design(design, files, r, None, plant, time_limit=60)


def test_the_generated_arm_c_passes_every_check_through_the_python_api():
    design = _setup()[0]
    reports = verify(design, time_limit=60)
    assert [r.name for r in reports] == ["arm", "arm_gpic"]
    for report in reports:
        assert {c.name for c in report.checks} == CHECKS | OUTLIER_CHECKS
        assert report.passed, [c for c in report.checks if not c.passed]


# The fast tier keeps the single joint's faults planted in the arm's C (verify's rows for
# J = 2); the arm's own five (FAULTS) are slow here because the fast tier meets each of
# them in tests/test_joints_c.py::test_planted_faults_fail_the_replay: the same mutation
# of the same C (M0 = matrix and model) fails the one-sample replay against the reference,
# the comparison of verify's "replay tau / x^, one sample" rows; test_tiers keeps it fast.
@pytest.mark.parametrize("fault", [pytest.param(f, marks=pytest.mark.slow if f in FAULTS else ()) for f in sorted(FAULTS | SINGLE_JOINT_FAULTS)])
def test_a_planted_fault_fails_a_check(fault):
    report = _verify((FAULTS | SINGLE_JOINT_FAULTS)[fault])
    failed = [c.name for c in report.checks if not c.passed]
    assert failed, f"{fault} passed every check"


#: mutation -> the check that first calls the planted code
FIRST_CALL = {
    "null_write_in_step": "closed loop",
    "abort_in_step": "closed loop",
    "exit_in_step": "closed loop",
    "null_write_in_law": "C API",
    "null_write_in_run": "C API",
    "abort_on_load": "load",
}


@pytest.mark.parametrize("crash", sorted(CRASHES))
def test_c_that_takes_its_process_down_is_one_check_failed(crash):
    with pytest.raises(CheckFailed, match=rf"^arm: check '{FIRST_CALL[crash]}' failed: the C (was killed by SIG|ended the process)"):
        _verify(CRASHES[crash])
