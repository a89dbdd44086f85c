"""The coarse-sensor criterion (designer/sensor_check.py) against hand computations."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from pathlib import Path

import pytest

from rftc.designer.design import derive
from rftc.designer.sensor_check import GAIN, RATIO, coarse_sensor_warning, count_level, resolution
from rftc.designer.spec.model import load_spec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"


@pytest.fixture(scope="module")
def paper():
    return derive(load_spec(EXAMPLE))


def test_count_level_bandwidths_by_hand(paper):
    delta = 2 * math.pi / 2**14
    level = count_level(paper, delta)
    # observer: poles at -120 (x5), so omega_o = 120; at one count every pole scales by delta^iota
    assert level.observer_gain == pytest.approx(math.exp(-(2 / 15) * math.log(delta)), rel=1e-12)
    assert level.observer_bandwidth == pytest.approx(120 * delta ** (-2 / 15), rel=1e-12)
    # law: c_1 = 3600, rho_1 = 7/13, n = 2: sqrt(3600 * delta^(7/13 - 1))
    assert level.law_bandwidth == pytest.approx(math.sqrt(3600 * delta ** (7 / 13 - 1)), rel=1e-12)
    assert level.ratio == pytest.approx(0.93, abs=0.01) and level.observer_gain == pytest.approx(2.85, abs=0.01)


@pytest.mark.parametrize("bits, coarse", [(12, True), (14, True), (16, False), (20, False)])
def test_bundled_design_is_warned_at_12_and_14_bits_only(paper, bits, coarse):
    warning = coarse_sensor_warning(paper, 2 * math.pi / 2**bits, f"{bits}-bit encoder")
    assert (warning is not None) == coarse
    if coarse:
        assert warning.startswith("rig.sensor: the") and "\n" not in warning and str(RATIO) in warning and str(GAIN) in warning


def test_ideal_sensor_linear_observer_and_baseline_are_quiet(paper):
    delta = 2 * math.pi / 2**12
    assert coarse_sensor_warning(paper, None, "ideal sensor") is None
    assert coarse_sensor_warning(paper.baseline(), delta, "12-bit encoder") is None
    spec = paper.spec
    lin_obs = derive(dataclasses.replace(spec, observer=dataclasses.replace(spec.observer, iota=Fraction(0))))
    assert coarse_sensor_warning(lin_obs, delta, "12-bit encoder") is None
    near_zero = derive(dataclasses.replace(spec, observer=dataclasses.replace(spec.observer, iota=Fraction(-2, 45))))
    assert count_level(near_zero, delta).observer_gain < GAIN  # 1.33: too close to linear to amplify
    assert coarse_sensor_warning(near_zero, delta, "12-bit encoder") is None


def test_resolution_of_noise_matches_quantisation_rms():
    # uniform quantisation error of step q has rms q/sqrt(12): noise sigma counts as a step sqrt(12)*sigma
    assert resolution(None, 1e-4) == pytest.approx(math.sqrt(12) * 1e-4)
    assert resolution(1e-3, None) == 1e-3 and resolution(None, None) is None
    assert resolution(3e-4, 1e-4) == pytest.approx(math.hypot(3e-4, math.sqrt(12) * 1e-4))
