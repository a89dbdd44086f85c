"""Run metrics against a synthetic run whose answers are known in closed form."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from rftc.verification.plants.chain import CHAIN
from rftc.verification.plants.manipulator import MANIPULATOR
from rftc.verification.studies.metrics import run_metrics

ANGLE = MANIPULATOR.output


def _run(error_amp: float, u: np.ndarray | None = None):
    t = np.arange(0, 6, 1e-3)
    r = np.stack([0.1 * np.sin(2 * np.pi * t), np.zeros_like(t), np.zeros_like(t)], axis=1)
    q = r[:, 0] + error_amp * np.sin(2 * np.pi * 3 * t)
    xhat = np.zeros((t.size, 5))
    xhat[:, 0] = q + 1e-3  # a constant estimation offset of 1 mrad
    xhat[:, 2] = 2.0  # ξ̂_0
    x = np.stack([q, np.zeros_like(t)], axis=1)
    return SimpleNamespace(t=t, r=r, x=x, output=q, xhat=xhat, u=np.ones_like(t) if u is None else u, n=2)


def test_band_rms_and_estimates_in_degrees():
    run = _run(0.01)
    m = run_metrics(run, (2.0, 6.0), 0.1, ANGLE, xi_true=np.full(run.t.size, 1.5))
    deg = 0.01 * 180 / math.pi
    assert m.stable
    assert m.band_min == pytest.approx(-deg, rel=1e-4) and m.band_max == pytest.approx(deg, rel=1e-4)
    assert m.rms_error == pytest.approx(deg / math.sqrt(2), rel=1e-3)
    assert m.estimate_rms == pytest.approx(1e-3 * 180 / math.pi)
    assert m.xi_estimate_rms == pytest.approx(0.5) and m.xi_rms == pytest.approx(1.5)
    assert m.max_abs_u == 1.0 and m.roughness == 0.0
    keys = m.as_dict(ANGLE)
    assert keys["band_min_deg"] == m.band_min and keys["q_estimate_rms_deg"] == m.estimate_rms and keys["max_abs_u"] == 1.0


def test_the_chain_channel_keeps_plain_units():
    """The same run on a plain channel: no degrees, and results.json keys without a unit."""
    run = _run(0.01)
    m = run_metrics(run, (2.0, 6.0), 0.1, CHAIN.output)
    assert m.band_max == pytest.approx(0.01, rel=1e-4) and m.estimate_rms == pytest.approx(1e-3)
    assert set(m.as_dict(CHAIN.output)) >= {"band_min", "band_width", "rms_error", "x_estimate_rms", "roughness"}
    # Stability compares the error with the amplitude in the same unit, whatever the scale.
    assert not run_metrics(run, (2.0, 6.0), 0.005, CHAIN.output).stable and not run_metrics(run, (2.0, 6.0), 0.005, ANGLE).stable


def test_roughness_of_alternating_torque():
    """u = 1 + (−1)^k·a: Δu alternates ±2a, so rms(Δu)/rms(u) = 2a/√(1 + a²)."""
    k = np.arange(6000)
    a = 0.1
    m = run_metrics(_run(0.01, 1 + a * (-1.0) ** k), (2.0, 6.0), 0.1, ANGLE)
    assert m.roughness == pytest.approx(2 * a / math.sqrt(1 + a * a), rel=1e-3)


def test_stability_needs_finite_samples_and_an_error_below_the_amplitude():
    assert not run_metrics(_run(0.2), (2.0, 6.0), 0.1, ANGLE).stable
    run = _run(0.01)
    run.x[100, 0] = np.nan
    m = run_metrics(run, (2.0, 6.0), 0.1, ANGLE)
    assert not m.stable and m.diverged and m.as_dict(ANGLE)["band_width_deg"] is None
    run = _run(0.01)
    run.output[-1] = 2e3  # finite but far beyond any tracking motion
    assert run_metrics(run, (2.0, 6.0), 0.1, ANGLE).diverged
