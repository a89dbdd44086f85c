"""Sensor robustness of a multi-joint design: experiment 1 (offload) with encoders of 2^b counts.

The multi-joint counterpart of the single-joint sweep's encoder rows (``app/robustness.py``):
the design's and its linear baseline's C in the loop on the rig's true arm, every joint read
through its own encoder of 2^b counts per revolution with its own zero offset, drawn per
realisation and joint (``sweep_runs.joint_offsets``), the same offsets for both designs.
An encoder's resolution and offsets are parameters of the compiled plant, so each design
is compiled once (:func:`robustness_loop`) and every (b, realisation) is a run of it.

Each run gives one row per joint: peak |e| in degrees and the torque's roughness over the
build's window (``joints_experiments.joint_metrics``), and the verdicts the sweep's rows
carry (``stable``: bounded and below the joint's amplitude; ``diverged``: not finite).
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.joints import JointsDesign
from rftc.designer.sensors import EncoderSensor
from rftc.verification.joints_cloop import ArmRun, JointsCLoop
from rftc.verification.joints_experiments import SUBSTEPS, experiment_window, joint_metrics, rig_references, run_samples
from rftc.verification.plant_arm import arm_plant
from rftc.verification.plants import Plant
from rftc.verification.sweep_runs import joint_offsets

VARIANTS = ("design", "baseline")
DEG = 180 / math.pi


def encoder(design: JointsDesign, bits: int) -> EncoderSensor:
    """The encoder of 2^bits counts every joint reads through (the spec's sensor delay, no noise)."""
    return EncoderSensor(bits, delay=design.spec.rig.sensor.delay)


def encoder_plant(design: JointsDesign, bits: int, offsets: tuple[Fraction, ...]) -> Plant:
    """The rig's true arm read through encoders of 2^bits counts, joint j's zero ``offsets[j]`` counts off."""
    rig = dataclasses.replace(design.spec.rig, sensor=encoder(design, bits))
    return arm_plant(rig, design.spec.ts, SUBSTEPS, offsets=tuple(float(o) for o in offsets))


def prepare(design: JointsDesign) -> None:
    """Compile the encoder plant's C here, before a pool forks: the workers link this one
    object (not one each), and its folder is this process's to remove. The build's own
    plant (the spec's sensor) starts compiling first, beside it, for the study to find."""
    from rftc.verification.cbuild import plant_object, start_plant_object

    start_plant_object(arm_plant(design.spec.rig, design.spec.ts, SUBSTEPS).model)
    plant_object(encoder_plant(design, 16, (Fraction(0),) * design.J).model)


def robustness_loop(design: JointsDesign, variant: str) -> JointsCLoop:
    """The C loop of ``variant`` (the design or its baseline) on the encoder plant: one
    compile, any bits and offsets being parameters of it."""
    d = design if variant == "design" else design.baseline()
    return JointsCLoop(dict(generate_files(d)), d, encoder_plant(design, 16, (Fraction(0),) * design.J))


def run_realisation(loop: JointsCLoop, design: JointsDesign, bits: int, offsets: tuple[Fraction, ...], r: np.ndarray | None = None) -> ArmRun:
    """Experiment 1 of ``loop`` with encoders of 2^bits counts zeroed at ``offsets`` (``r``
    the references, when already made)."""
    r = rig_references(design, run_samples(design)) if r is None else r
    return loop.run(r, float(design.spec.ts), plant=encoder_plant(design, bits, offsets))


def variant_rows(design: JointsDesign, variant: str, bits: tuple[int, ...], realisations: int, seed: int) -> list[dict[str, object]]:
    """Every run of ``variant`` (compiled here: one pool task per variant): for each b in
    ``bits`` and realisation i < ``realisations``, one row per joint. The row's ``point``
    is the (b, variant) cell's index in the table's order (b by b, the design first)."""
    loop = robustness_loop(design, variant)
    ts, window = float(design.spec.ts), experiment_window(design)
    amplitudes = [float(j.reference.amplitude) for j in design.spec.rig.joints]  # degrees
    r = rig_references(design, run_samples(design))
    out: list[dict[str, object]] = []
    for k, b in enumerate(bits):
        for i in range(realisations):
            offsets = joint_offsets(seed, i, design.J)
            run = run_realisation(loop, design, b, offsets, r)
            for j, m in enumerate(joint_metrics(run, ts, window)):
                peak = m.peak_error * DEG
                out.append(
                    {
                        "point": 2 * k + VARIANTS.index(variant),
                        "variant": variant,
                        "bits": b,
                        "realisation": i,
                        "joint": j,
                        "offset_counts": float(offsets[j]),
                        "certified": True,
                        "diverged": not m.finite,
                        "stable": m.finite and peak < amplitudes[j],
                        "peak_error": peak if m.finite else math.nan,
                        "roughness": m.roughness,
                    }
                )
    return out
