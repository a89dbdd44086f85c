"""Verify one design's C against the reference on one experiment of the rig.

``verify_design`` runs the reference closed loop, compiles the C with the driver and
the plant, and returns a :class:`~verification.checks.DesignReport`; the command
(``verification/command.py``) only chooses the C folders and prints the reports.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from designer.design import Design
from designer.errors import SpecError
from verification.cbuild import build_library
from verification.checks import Check, DesignReport, api_checks, closed_loop_checks, replay_checks
from verification.experiments import SUBSTEPS, Experiment, experiment_signals, rig_plant, run_experiment


def verify_design(design: Design, c_dir: Path, source: str, exp: Experiment, substeps: int = SUBSTEPS) -> DesignReport:
    """All checks of ``design`` against the C in ``c_dir`` on experiment ``exp``.

    Args:
        design: the derived design (its name is the C prefix).
        c_dir: folder holding ``<name>.h`` and ``<name>.c``.
        source: where the C came from, for the report ("generated", "--c-dir").
        exp: the experiment (its gain factor must be 1: the C carries the spec's ψ0).
        substeps: RK4 steps of the plant per sample, shared by reference and C loop.
    """
    if exp.gain_factor != 1:
        raise SpecError("experiment", "verify compares the C of the spec itself; the gain factor must be 1", str(exp.gain_factor))
    name = design.name
    report = DesignReport(name, source)
    ref = run_experiment(design, exp, substeps)
    report.timings["reference"] = ref.seconds
    # A loop that does not track at all makes every later comparison meaningless.
    window = (ref.t >= exp.band_window[0]) & (ref.t <= exp.band_window[1])
    amplitude = float(np.radians(float(exp.amplitude_deg)))
    finite = bool(np.isfinite(ref.x).all() and np.isfinite(ref.u).all())
    tracks = finite and float(np.abs(ref.error[window]).max()) < amplitude
    report.checks.append(Check(name, "reference closed loop tracks q_r", None, None, tracks, "finite, |q - q_r| < A in the band window"))
    plant = rig_plant(design.spec, substeps)
    start = time.perf_counter()
    lib = build_library(c_dir, name, plant.model)
    report.timings["C build"] = time.perf_counter() - start
    orders = (lib.n, lib.m) == (design.n, design.m)
    report.checks.append(Check(name, "C orders n, m match the design", None, None, orders, f"C has n = {lib.n}, m = {lib.m}"))
    if not orders:
        return report  # the buffers below are sized from the design; stop before misusing them
    report.checks += replay_checks(name, lib, ref, report)
    report.checks += closed_loop_checks(name, lib, plant, experiment_signals(design.spec, exp), ref, exp.band_window, report)
    report.checks += api_checks(name, lib, ref)
    return report
