"""A pytest plugin for tests/test_tiers.py: with ``-p tier_probe``, a collection prints one
line per test, ``TIER slow <node id>`` or ``TIER fast <node id>`` (fast: what
``-m "not slow"`` selects), so one child collection tells both tiers apart."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        print(f"TIER {'slow' if item.get_closest_marker('slow') else 'fast'} {item.nodeid}")
