"""Verification of rftc designs: CasADi plants, an independent reference, C in the loop.

Importing this package is cheap (the CLI imports ``rftc.verify_command``); the names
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
  ``rftc verify`` (its table is printed by ``rftc.verify_command.format_reports``); the C
  runs in child processes with a time limit (``c_child``).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Experiment": "experiments",
    "paper_experiment": "experiments",
    "run_experiment": "experiments",
    "error_band": "experiments",
    "experiment_signals": "experiments",
    "rig_plant": "experiments",
    "Signals": "reference_loop",
    "Trajectory": "reference_loop",
    "simulate": "reference_loop",
    "ReferenceController": "reference",
    "chain_plant": "plant_chain",
    "manipulator_plant": "plant_manipulator",
    "PLANT_KINDS": "plant_kinds",
    "write_tree": "files",
    "build_library": "cbuild",
    "c_closed_loop": "c_loop",
    "replay": "c_loop",
    "replay_sync": "c_loop",
    "run_c_experiment": "c_experiment",
    "verify_design": "checks",
    "VerificationReport": "checks",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'rftc.verification' has no attribute {name!r}")
    return getattr(importlib.import_module(f"rftc.verification.{_EXPORTS[name]}"), name)
