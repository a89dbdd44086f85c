"""verification.checks.innovation_check: |y − x̂_0| of the reference run, in each sample order."""

from __future__ import annotations

import numpy as np
import pytest
from spec_docs import example_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec
from rftc.verification.checks.verify import innovation_check
from rftc.verification.reference.loop import Trajectory


def _design(limit, scheme="euler"):
    doc = example_doc()
    doc["codegen"]["scheme"] = scheme
    if limit is not None:
        doc["observer"]["innovation_limit"] = limit
    return derive(parse_spec(doc))


def _trajectory(y, x0):
    k = len(y)
    return Trajectory(
        t=np.arange(k) * 1e-4,
        r=np.zeros((k, 3)),
        x=np.zeros((k, 2)),
        xhat=np.column_stack([x0, np.zeros((k, 4))]),
        y=np.asarray(y),
        u=np.zeros(k),
        output=np.zeros(k),
        n=2,
    )


def test_no_limit_no_row():
    assert innovation_check(_design(False), _trajectory([0.0], [0.0])) is None


@pytest.mark.parametrize(("scheme", "worst"), [("euler", 0.3), ("implicit", 0.5)])
def test_the_innovation_is_taken_against_the_estimate_held_before_the_step(scheme, worst):
    # rows: y_k and the recorded x̂_0; predictor order records x̂ before the step (the
    # innovation is row by row: 0.1, 0.3, 0.2), current order after it (y_k against the
    # row before, x̂_0 = y_0 first: 0, 0.5, 0.4, by hand)
    traj = _trajectory([1.0, 1.4, 1.5], [0.9, 1.1, 1.3])
    row = innovation_check(_design("0.45", scheme), traj)
    assert row is not None and row.value == pytest.approx(worst) and row.passed == (worst <= 0.45)
    assert row.tolerance == pytest.approx(0.45)
