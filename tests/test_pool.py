"""The pool the build shares its independent runs on: ordered results, real workers, errors
that come back whole, and no hang on a task that cannot be sent."""

from __future__ import annotations

import os
from functools import partial

import pytest

from rftc.designer.errors import SpecError
from rftc.verification.pool import WORKERS_ENV, Pool, call, default_workers


def _square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def _refuse(field: str) -> None:
    raise SpecError(field, "must be refused", 3)


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_the_order_asked(workers):
    with Pool(workers) as pool:
        out = pool.map(_square_and_pid, range(20))
    assert [v for v, _ in out] == [x * x for x in range(20)]
    pids = {pid for _, pid in out}
    if workers == 1:
        assert pids == {os.getpid()}  # in the calling process, no pool
    else:
        assert os.getpid() not in pids  # the work ran in worker processes


def test_a_task_error_comes_back_with_its_fields():
    with Pool(2) as pool, pytest.raises(SpecError) as exc:
        pool.map(call, [partial(_refuse, "rig.duration")])
    assert exc.value.field == "rig.duration" and str(exc.value) == "rig.duration: must be refused, got 3"


def test_a_task_that_cannot_be_sent_raises_instead_of_hanging():
    with pytest.raises(Exception, match="pickle"), Pool(2) as pool:
        pool.map(call, [lambda: 1])


def test_workers_from_the_environment(monkeypatch):
    monkeypatch.setenv(WORKERS_ENV, "3")
    assert default_workers() == 3 and Pool().workers == 3
    monkeypatch.setenv(WORKERS_ENV, "0")
    with pytest.raises(SpecError, match=WORKERS_ENV):
        default_workers()
    monkeypatch.delenv(WORKERS_ENV)
    assert 1 <= default_workers() <= 2
