"""One of the paper's experiments with the generated C in the loop (``c_loop``) on the spec's rig.

Here, not in ``c_loop``: the C harness runs any signals; the paper's experiments
(``experiments``) are defined above it, and a run of one uses both.
"""

from __future__ import annotations

from pathlib import Path

from rftc.designer.design import Design
from rftc.verification.experiments import SUBSTEPS, Experiment, experiment_signals, rig_plant
from rftc.verification.harness.build import build_library, law_after_observe
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.reference.loop import Trajectory


def run_c_experiment(design: Design, c_dir: Path, exp: Experiment, substeps: int = SUBSTEPS) -> Trajectory:
    """Compile ``c_dir/<name>.c`` and run it in the loop of experiment ``exp``.

    The C carries the spec's ψ0, so experiment 3's gain factor must be baked into the
    C itself (generate it from the detuned spec) and ``exp.gain_factor`` must be 1.
    """
    if exp.gain_factor != 1:
        raise ValueError("run_c_experiment: generate the C from the detuned spec and pass gain_factor 1")
    plant = rig_plant(design.spec, substeps)
    lib = build_library(c_dir, design.name, plant.model, law_after_observe=law_after_observe(design))
    return c_closed_loop(lib, plant, experiment_signals(design.spec, exp))
