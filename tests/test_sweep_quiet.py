"""A finished sweep ends on rftc's own lines: the LocalCluster's workers log below CRITICAL
nowhere (attack round 2: on a busy machine a worker's heartbeat met the scheduler closing and
printed a CommClosedError traceback at ERROR after a sweep that exited 0)."""

from __future__ import annotations

import logging

import pytest

from rftc.sweeps.engine import dask_client

pytestmark = pytest.mark.slow  # a LocalCluster start


def _levels() -> tuple[int, int]:
    return logging.getLogger("distributed.worker").getEffectiveLevel(), logging.getLogger("distributed").getEffectiveLevel()


def test_the_workers_log_only_critical():
    with dask_client(workers=1) as client:
        levels = client.run(_levels)  # in the worker process
    assert levels and all(level >= logging.CRITICAL for pair in levels.values() for level in pair)
