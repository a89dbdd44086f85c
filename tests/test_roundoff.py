"""The round-off yardstick of rftc verify (verification/reference/roundoff.py): its pieces against
independent computations, and that it tells a loop that damps round-off from one that
amplifies it."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from spec_docs import minimal_doc

from rftc import derive, parse_spec
from rftc.designer.codegen import generate_files
from rftc.verification.checks.verify import Check, _within_spread
from rftc.verification.experiments import error_band, experiment_signals, paper_experiment, rig_plant, run_experiment
from rftc.verification.harness.build import build_library
from rftc.verification.harness.files import write_tree
from rftc.verification.harness.loop import replay
from rftc.verification.plants.model import plant_functions
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.roundoff import SAFETY, Spread, band_deviation, max_rel, playback, resolution, rounded, with_rounded_sensor


def _design(n: int, m: int, linear: bool = False):
    doc = minimal_doc(n, m)
    doc["rig"] = {"kind": "chain", "duration": 1}
    design = derive(parse_spec(doc))
    return design.baseline() if linear else design


@pytest.mark.parametrize("magnitude", [0.5, 0.7, 3.0, 1e-3, 123.0])
def test_resolution_is_one_ulp_of_the_scalar(magnitude):
    assert resolution("double", magnitude) == np.spacing(magnitude)
    assert resolution("float", magnitude) == float(np.spacing(np.float32(magnitude)))


def test_rounding_by_hand_and_in_casadi():
    y = np.array([0.0, 0.3, 0.74, -1.26])
    assert rounded(y, 0.5, 0.0).tolist() == [0.0, 0.5, 0.5, -1.5]
    assert rounded(y, 0.5, 0.25).tolist() == [-0.125, 0.375, 0.875, -1.125]  # the grid 0.5·(k − 0.25)
    plant = with_rounded_sensor(rig_plant(_design(2, 1).spec), 0.5, 0.25)
    sensor = plant_functions(plant.model)[1]
    for value in y:
        assert float(sensor([value, 0.0], 0.0, np.asarray(plant.params))) == rounded(np.array([value]), 0.5, 0.25)[0]


def test_playback_is_the_free_running_replay_of_the_c():
    """For the linear baseline round-off does not grow, so the reference controller fed the
    recorded y and the C fed the same y must agree to round-off: two implementations of
    the same free run."""
    design = _design(3, 2, linear=True)
    exp = paper_experiment(design.spec, 1)
    ref = run_experiment(design, exp)
    back = playback(ReferenceController.from_design(design), ref.y, ref.t, ref.r)
    assert float(max_rel(back.xhat, ref.xhat, np.abs(ref.xhat).max(axis=0)).max()) < 1e-12
    with tempfile.TemporaryDirectory() as tmp:
        write_tree(Path(tmp), generate_files(design))
        c = replay(build_library(Path(tmp), design.name, rig_plant(design.spec).model), ref.y, ref.r)
    assert float(max_rel(c.xhat, back.xhat, np.abs(ref.xhat).max(axis=0)).max()) < 1e-12


def _spread(design, scalar="double") -> Spread:
    exp = paper_experiment(design.spec, 1)
    ref = run_experiment(design, exp)
    band = error_band(ref, exp.band_window, exp.channel)
    return Spread(design, rig_plant(design.spec), experiment_signals(design.spec, exp), ref, exp.band_window, band, 1.0, scalar)


def test_the_spread_tells_a_damping_loop_from_an_amplifying_one():
    linear, amplifying = _spread(_design(3, 2, linear=True)), _spread(_design(3, 2))
    assert linear.closed_loop < 1e-13 and linear.free < 1e-12  # round-off stays round-off
    assert amplifying.closed_loop > 1e-6 and amplifying.free > 1e-6  # a ulp grows past the fixed tolerances
    assert _spread(_design(3, 2, linear=True), "float").closed_loop > 1e3 * linear.closed_loop  # coarser numbers, wider


def test_a_band_moves_at_most_by_the_output_difference_inside_its_window():
    """max(|Δmin|, |Δmax|) of two error bands ≤ max |Δy| over the window: the bound the
    band's spread rests on, checked on two rounded reference runs."""
    s = _spread(_design(3, 2))
    inside = (s.ref.t >= s.window[0]) & (s.ref.t <= s.window[1])
    for other in s._loops[1:]:
        got = error_band(other, s.window, paper_experiment(s.design.spec, 1).channel)
        moved = band_deviation(s.band, got) * max(abs(s.band[0]), abs(s.band[1]))
        assert moved <= float(np.abs(other.output[inside] - s.ref.output[inside]).max()) * (1 + 1e-12)


def test_the_spread_is_measured_only_past_the_fixed_tolerance():
    def never() -> float:
        raise AssertionError("the spread must not be computed")

    assert _within_spread("d", "c", 1e-7, 1e-6, "", never) == Check("d", "c", 1e-7, 1e-6, True, "")
    wide = _within_spread("d", "c", 3e-6, 1e-6, "n", lambda: 1e-6)
    assert wide.passed and wide.tolerance == SAFETY * 1e-6 and "round-off spread" in wide.note
    assert not _within_spread("d", "c", 3e-6, 1e-6, "n", lambda: 1e-9).passed  # narrower spread: the fixed tolerance stands
    assert not _within_spread("d", "c", float("inf"), 1e-6, "n", lambda: 1.0).passed  # a diverged C is never excused
