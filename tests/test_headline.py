"""The report's headline verdicts: chatter, saturation and loss are findings, stated by rule.

The numbers of the chatter case are the issue's (a third-order spec from ``rftc new``:
roughness 0.89 against the baseline's 0.006, max |u| 535 against 102); the saturation
fractions are counted by hand on a short input.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from rftc.reporting.headline import CHATTER_FACTOR, RunFigures, _at_bound, _judge, run_figures

NAMES = ("chain", "chain_gpic")


def figures(roughness: float, max_u: float, band: float = 0.01, stable: bool = True, diverged: bool = False, at_bound: float = 0.0) -> RunFigures:
    return RunFigures(diverged, stable, band / 2, 0.2, band, roughness, max_u, at_bound)


def test_the_issues_chatter_is_a_finding_with_its_numbers():
    findings, verdict, warnings = _judge(figures(0.89, 535), figures(0.006, 102), 7.87, NAMES, "", "input")
    assert "chatter" in findings
    assert "CHATTER" in verdict and "0.89" in verdict and "0.006" in verdict
    (warning,) = warnings
    assert "535" in warning and "102" in warning and f"{CHATTER_FACTOR:g} times" in warning
    # the band is still narrower, and the verdict says so too: the finding does not hide the ratio
    assert "7.87× narrower" in verdict


def test_a_rougher_input_below_the_factor_is_not_chatter():
    findings, verdict, warnings = _judge(figures(0.055, 110), figures(0.006, 102), 2.0, NAMES, "", "input")  # ×9.2 < ×10
    assert findings == () and warnings == () and "CHATTER" not in verdict


def test_a_smooth_input_is_never_chatter_whatever_the_ratio():
    findings, _, _ = _judge(figures(0.045, 110), figures(1e-4, 102), 2.0, NAMES, "", "input")  # ×450, but a 4.5 % jitter
    assert "chatter" not in findings


def test_a_wider_band_is_a_loss_naming_the_factor():
    findings, verdict, warnings = _judge(figures(0.01, 100), figures(0.01, 100), 0.5, NAMES, "", "input")
    assert findings == ("loss",) and "2× narrower" in verdict and "chain_gpic's error band is 2 times narrower" in warnings[0]


def test_a_diverged_design_is_named_and_a_loss():
    nan = math.nan
    gone = RunFigures(True, False, nan, nan, nan, nan, nan, 0.0)
    findings, verdict, _ = _judge(gone, figures(0.01, 100), None, NAMES, "", "input")
    assert set(findings) == {"diverged", "loss"} and "DIVERGED: chain" in verdict


def test_the_fraction_of_samples_at_the_bound_is_counted():
    u = np.array([5.0, 4.0, -5.0, 0.0, 5.0, -4.9, 1.0, 2.0])  # 2 at +5, 1 at -5: 3 of 8
    assert _at_bound(u, (-5.0, 5.0)) == pytest.approx(3 / 8)
    assert _at_bound(u, (None, 5.0)) == pytest.approx(2 / 8)
    assert _at_bound(u, (None, None)) == 0.0


def test_saturation_is_a_finding_for_the_ideal_sensor_too():
    findings, verdict, warnings = _judge(figures(0.01, 5, at_bound=0.25), figures(0.01, 4), 3.0, NAMES, "", "torque")
    assert "saturation" in findings and "25 %" in verdict and "controller.u_min/u_max" in warnings[0]


def test_run_figures_split_the_start_up_from_the_steady_peak():
    # error 1.0 before t0 = 2 s (the start-up), 0.1 after; the steady peak is the metrics' band
    t = np.arange(0.0, 4.0, 0.5)
    error = np.where(t < 2.0, 1.0, 0.1)
    traj = SimpleNamespace(t=t, error=error, u=np.zeros(t.size))
    metrics = SimpleNamespace(diverged=False, stable=True, band_min=-0.1, band_max=0.1, band_width=0.2, roughness=0.0, max_abs_u=0.0)
    comp = SimpleNamespace(experiment=SimpleNamespace(band_window=(2.0, 4.0), channel=SimpleNamespace(scale=1.0)))
    fig = run_figures(SimpleNamespace(traj=traj, metrics=metrics), comp, (None, None))
    assert fig.peak_error == pytest.approx(0.1) and fig.startup_peak_error == pytest.approx(1.0)
