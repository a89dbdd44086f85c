"""Verification of rftc designs: CasADi plants, an independent reference, C in the loop.

Importing this package is cheap (the CLI imports ``rftc.commands.verify``); the names
below load their modules, and CasADi, on first use.

- ``run_experiment(design, exp) -> Trajectory``: the reference closed loop of a paper
  experiment (``paper_experiment(spec, 1 | 2 | 3, gain_factor)``) on the spec's rig;
  ``Trajectory`` has ``t, r, output, reference, error, u, y, x, xhat, xi_hat`` (one row per sample).
- ``simulate(ReferenceController.from_design(d), plant, Signals(t, r, load))``: any loop.
- ``chain_plant(...)``, ``manipulator_plant(rig, m0, ts)``: the plants; ``PLANT_KINDS``
  the registry of rig kinds (``rig_plant(spec)`` builds the spec's).
- ``build_library(c_dir, name, plant.model)``, ``c_closed_loop(lib, plant, signals)``,
  ``replay(lib, y, r)``, ``replay_sync(...)``, ``run_c_experiment(design, c_dir, exp)``.
- ``verify_design(design, c_dir, source, exp) -> VerificationReport``: the checks of
  ``rftc verify`` (its table is printed by ``rftc.commands.verify.format_reports``); the C
  runs in child processes with a time limit (``c_child``).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Experiment": "rftc.verification.experiments",
    "paper_experiment": "rftc.verification.experiments",
    "run_experiment": "rftc.verification.experiments",
    "error_band": "rftc.verification.experiments",
    "experiment_signals": "rftc.verification.experiments",
    "rig_plant": "rftc.verification.experiments",
    "Signals": "rftc.verification.reference.loop",
    "Trajectory": "rftc.verification.reference.loop",
    "simulate": "rftc.verification.reference.loop",
    "ReferenceController": "rftc.verification.reference.law",
    "chain_plant": "rftc.verification.plants.chain",
    "manipulator_plant": "rftc.verification.plants.manipulator",
    "PLANT_KINDS": "rftc.verification.plants.kinds",
    "write_tree": "rftc.verification.harness.files",
    "build_library": "rftc.verification.harness.build",
    "c_closed_loop": "rftc.verification.harness.loop",
    "replay": "rftc.verification.harness.loop",
    "replay_sync": "rftc.verification.harness.loop",
    "run_c_experiment": "rftc.verification.studies.c_experiment",
    "verify_design": "rftc.verification.checks.verify",
    "VerificationReport": "rftc.verification.checks.verify",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'rftc.verification' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
