"""One run of a sweep: a design point and a realisation -> one row of metrics.

The generated C runs in the loop around the CasADi-generated plant (``cdriver``), as in
``rftc verify``. A design point is compiled once (:func:`compile_point` returns the
shared object's bytes, so a scheduler can ship it to any worker) and loaded once per
process (:func:`load_point`); :func:`run_batch` then runs many realisations of it, which
is what a sweep's task is: one run costs tens of milliseconds, a task a few.

A realisation k of a point draws what a real sensor leaves to chance, from
``SeedSequence([base_seed, k])`` alone (the same draws for every point, so points are
compared under common random numbers): the encoder's zero offset, uniform in [0, 1)
counts, and the noise seed. A field the sweep fixes itself (``--set rig.sensor.offset=0``)
is not drawn. Everything here is deterministic: a row is a function of (point,
realisation) alone, whichever process computes it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tempfile
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.joints import JointsDesign
from rftc.designer.rigs.sensors import EncoderSensor
from rftc.designer.spec.model import Spec
from rftc.verification.experiments import (
    SUBSTEPS,
    detuned,
    experiment_signals,
    experiment_window,
    joint_metrics,
    paper_experiment,
    rig_plant,
    rig_references,
    run_samples,
    with_sensor,
)
from rftc.verification.harness.build import CLibrary, compile_shared, law_after_observe, plant_object, start_plant_object
from rftc.verification.harness.driver import write_driver
from rftc.verification.harness.joints_cloop import ArmRun, JointsCLoop
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.model import Plant
from rftc.verification.plants.sensors import noise_sequence
from rftc.verification.reference.loop import Signals
from rftc.verification.studies.metrics import run_metrics

#: Metric columns of a row, in order, over the band window t ∈ [2, T]; the error columns in
#: the display unit of the rig's output (degrees for the manipulator), peak_error = max |e|.
METRICS = ("stable", "diverged", "peak_error", "band_min", "band_max", "band_width", "rms_error", "roughness", "max_abs_u")
#: Columns of what the run's sensor used: the encoder's zero offset in counts (nan without an
#: encoder) and the noise seed (-1 without noise).
SENSOR_COLUMNS = ("offset_counts", "noise_seed")
DRAWS = ("offset", "seed")  # the sensor fields a realisation draws unless the sweep fixes them
#: The key of a row's time series (``Point.traces``: a dict of TRACE_FIELDS' arrays), which
#: is not a column: the sweep writes it to a file of its own and drops it from the row.
TRACE, TRACE_FIELDS = "_trace", ("t", "r", "output", "y", "x", "xhat", "u")
#: Columns that describe how the row was computed rather than what it measured.
RUN_COLUMNS = ("certified", "samples", "seconds")


@dataclass(frozen=True)
class Point:
    """What one compiled C serves: a spec (with its rig), the experiment and the gain factor f.

    ``gain_factor`` f builds the controller and observer with f·M0 (paper experiment 3)
    while the plant keeps the true M0; ``experiment`` is the paper's 1, 2 or 3.
    """

    spec: Spec
    experiment: int = 1
    gain_factor: Fraction = field(default=Fraction(1))
    draws: tuple[str, ...] = DRAWS  # which sensor fields realisations draw
    traces: bool = False  # each row carries its run's time series under TRACE (``rftc sweep --traces``)

    def design(self) -> Design:
        """The design the C is generated from (detuned by f)."""
        return detuned(derive(self.spec), self.gain_factor)


def realisation_seed(base_seed: int, index: int) -> int:
    """The seed of realisation ``index``: independent streams for every (base, index)."""
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1)[0])


def _offset(word: int) -> Fraction:
    """An encoder zero offset from a 32-bit draw: uniform in [0, 1) counts, exact in binary."""
    return Fraction(word, 2**32)


def joint_offsets(base_seed: int, index: int, joints: int) -> tuple[Fraction, ...]:
    """Realisation ``index``'s encoder zero offset for each of ``joints`` encoders (one per
    joint of an arm), joint j's from its own stream (base_seed, index, 1, j)."""
    return tuple(_offset(int(np.random.SeedSequence([base_seed, index, 1, j]).generate_state(1)[0])) for j in range(joints))


def realise(spec: Spec, draws: tuple[str, ...], base_seed: int, index: int) -> Spec:
    """The spec with realisation ``index``'s encoder offset and noise seed in its sensor."""
    assert spec.rig is not None
    sensor = spec.rig.sensor
    offset_draw, seed_draw = (int(v) for v in np.random.SeedSequence([base_seed, index, 1]).generate_state(2))
    changes: dict[str, object] = {}
    if "offset" in draws and isinstance(sensor, EncoderSensor):
        changes["offset"] = _offset(offset_draw)
    if "seed" in draws and sensor.noise_sigma() is not None:
        changes["seed"] = seed_draw
    return with_sensor(spec, dataclasses.replace(sensor, **changes)) if changes else spec


def sensor_columns(spec: Spec) -> dict[str, object]:
    """What the run's sensor used, for the row (SENSOR_COLUMNS)."""
    assert spec.rig is not None
    sensor = spec.rig.sensor
    offset = float(sensor.offset) if isinstance(sensor, EncoderSensor) else math.nan
    seed = int(getattr(sensor, "seed", 0)) if sensor.noise_sigma() is not None else -1
    return {"offset_counts": offset, "noise_seed": seed}


def compile_key(point: Point) -> tuple[object, ...]:
    """What :func:`compile_point`'s output depends on: points with equal keys share one
    shared object (the sensor's resolution and offset are parameters of the plant model,
    so an encoder sweep is a handful of compiles, not one per point)."""
    if not derive(point.spec).certified:
        return (None,)
    design = point.design()
    # The spec's hash is in the files' banner comments alone, and a point's spec differs
    # from the next in its sensor: the compiled code does not depend on it.
    files = {name: text.replace(design.spec.source_sha256, "") for name, text in generate_files(design).items()}
    return (tuple(sorted(files.items())), rig_plant(point.spec).model)


def compile_point(point: Point) -> bytes | None:
    """The shared object (controller + driver + plant) of ``point``, or None if not certified."""
    base = derive(point.spec)
    if not base.certified:
        return None
    design = point.design()
    plant = rig_plant(point.spec)
    with tempfile.TemporaryDirectory(prefix="rftc-sweep-c-") as tmp:
        work = Path(tmp)
        for name, text in generate_files(design).items():
            (work / name).write_text(text)
        driver, _plant_c = write_driver(design.name, plant.model, work)  # the plant's header beside the driver
        plant_o, _ = plant_object(plant.model)  # compiled once per model and process (most of a point's compile time)
        order = ("RFTC_LAW_AFTER_OBSERVE",) if law_after_observe(design) else ()  # the driver records the law's x̂
        out = compile_shared([work / f"{design.name}.c", driver, plant_o], [work], work / f"lib{design.name}.so", ("RFTC_WITH_PLANT", *order))
        return out.read_bytes()


_LOADED: dict[str, CLibrary] = {}  # per process: sha256 of the shared object -> library


def load_point(point: Point, shared_object: bytes) -> CLibrary:
    """Load (once per process) the library :func:`compile_point` built."""
    key = hashlib.sha256(shared_object).hexdigest()
    lib = _LOADED.get(key)
    if lib is None:
        with tempfile.TemporaryDirectory(prefix="rftc-sweep-so-") as tmp:
            path = Path(tmp) / f"lib{key[:16]}.so"
            path.write_bytes(shared_object)
            design = point.design()
            lib = CLibrary(path, design.name, rig_plant(point.spec).model, law_after_observe(design))  # the mapping outlives the file
        _LOADED[key] = lib
    return lib


def _row(point: Point, lib: CLibrary, realisation: int, base_seed: int, shared: Signals) -> dict[str, object]:
    spec = realise(point.spec, point.draws, base_seed, realisation)
    assert spec.rig is not None
    exp = paper_experiment(spec, point.experiment, point.gain_factor)
    plant = rig_plant(spec)
    signals = dataclasses.replace(shared, noise=noise_sequence(spec.rig.sensor, shared.samples))  # only the draws differ
    start = time.perf_counter()
    traj = c_closed_loop(lib, plant, signals)
    m = run_metrics(traj, exp.band_window, exp.amplitude_model, exp.channel)
    seconds = time.perf_counter() - start
    values = {
        "stable": m.stable,
        "diverged": m.diverged,
        "peak_error": max(abs(m.band_min), abs(m.band_max)) if not m.diverged else math.nan,
        "band_min": m.band_min,
        "band_max": m.band_max,
        "band_width": m.band_width,
        "rms_error": m.rms_error,
        "roughness": m.roughness,
        "max_abs_u": m.max_abs_u,
    }
    head = {"realisation": realisation, "seed": realisation_seed(base_seed, realisation), **sensor_columns(spec)}
    row = {**head, **values, "certified": True, "samples": signals.samples, "seconds": seconds}
    if point.traces:
        row[TRACE] = {name: getattr(traj, name) for name in TRACE_FIELDS}
    return row


def uncertified_row(point: Point, realisation: int, base_seed: int) -> dict[str, object]:
    """The row of a design point that is not certified Hurwitz: nothing was run."""
    values: dict[str, object] = dict.fromkeys(METRICS, math.nan)
    values.update(stable=False, diverged=False)
    spec = realise(point.spec, point.draws, base_seed, realisation)
    head = {"realisation": realisation, "seed": realisation_seed(base_seed, realisation), **sensor_columns(spec)}
    return {**head, **values, "certified": False, "samples": 0, "seconds": 0.0}


def run_batch(point: Point, shared_object: bytes | None, realisations: list[int], base_seed: int) -> list[dict[str, object]]:
    """Rows of ``realisations`` of ``point`` (one compiled C, loaded once per process)."""
    if shared_object is None:
        return [uncertified_row(point, k, base_seed) for k in realisations]
    lib = load_point(point, shared_object)
    shared = experiment_signals(point.spec, paper_experiment(point.spec, point.experiment, point.gain_factor))
    return [_row(point, lib, k, base_seed, shared) for k in realisations]


def evaluate(point: Point, realisation: int, base_seed: int) -> dict[str, object]:
    """One row computed in this process alone (compile, load, run): the serial path."""
    return run_batch(point, compile_point(point), [realisation], base_seed)[0]


#: the arm's encoder runs: the design and its linear baseline
ARM_VARIANTS = ("design", "baseline")
_DEG = 180 / math.pi


def arm_encoder(design: JointsDesign, bits: int) -> EncoderSensor:
    """The encoder of 2^bits counts every joint reads through (the spec's sensor delay, no noise)."""
    return EncoderSensor(bits, delay=design.spec.rig.sensor.delay)


def arm_encoder_plant(design: JointsDesign, bits: int, offsets: tuple[Fraction, ...]) -> Plant:
    """The rig's true arm read through encoders of 2^bits counts, joint j's zero ``offsets[j]`` counts off."""
    rig = dataclasses.replace(design.spec.rig, sensor=arm_encoder(design, bits))
    return arm_plant(rig, design.spec.ts, SUBSTEPS, offsets=tuple(float(o) for o in offsets))


def prepare_arm_encoders(design: JointsDesign) -> None:
    """Compile the encoder plant's C here, before a pool forks: the workers link this one
    object (not one each), and its folder is this process's to remove. The build's own
    plant (the spec's sensor) starts compiling first, beside it, for the study to find."""
    start_plant_object(arm_plant(design.spec.rig, design.spec.ts, SUBSTEPS).model)
    plant_object(arm_encoder_plant(design, 16, (Fraction(0),) * design.J).model)


def arm_encoder_loop(design: JointsDesign, variant: str) -> JointsCLoop:
    """The C loop of ``variant`` (the design or its baseline) on the encoder plant: one
    compile, any bits and offsets being parameters of it."""
    d = design if variant == "design" else design.baseline()
    return JointsCLoop(dict(generate_files(d)), d, arm_encoder_plant(design, 16, (Fraction(0),) * design.J))


def run_arm_realisation(loop: JointsCLoop, design: JointsDesign, bits: int, offsets: tuple[Fraction, ...], r: np.ndarray | None = None) -> ArmRun:
    """Experiment 1 of ``loop`` with encoders of 2^bits counts zeroed at ``offsets`` (``r``
    the references, when already made)."""
    r = rig_references(design, run_samples(design)) if r is None else r
    return loop.run(r, float(design.spec.ts), plant=arm_encoder_plant(design, bits, offsets))


def arm_variant_rows(design: JointsDesign, variant: str, bits: tuple[int, ...], realisations: int, seed: int) -> list[dict[str, object]]:
    """Every run of ``variant`` (compiled here: one pool task per variant): for each b in
    ``bits`` and realisation i < ``realisations``, one row per joint. The row's ``point``
    is the (b, variant) cell's index in the table's order (b by b, the design first)."""
    loop = arm_encoder_loop(design, variant)
    ts, window = float(design.spec.ts), experiment_window(design)
    amplitudes = [float(j.reference.amplitude) for j in design.spec.rig.joints]  # degrees
    r = rig_references(design, run_samples(design))
    out: list[dict[str, object]] = []
    for k, b in enumerate(bits):
        for i in range(realisations):
            offsets = joint_offsets(seed, i, design.J)
            run = run_arm_realisation(loop, design, b, offsets, r)
            for j, m in enumerate(joint_metrics(run, ts, window)):
                peak = m.peak_error * _DEG
                out.append(
                    {
                        "point": 2 * k + ARM_VARIANTS.index(variant),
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
