"""One run of a sweep: a design point and a realisation -> one row of metrics.

The generated C runs in the loop around the CasADi-generated plant (``cdriver``), as in
``rftc verify``. A design point is compiled once (:func:`compile_point` returns the
shared object's bytes, so a scheduler can ship it to any worker) and loaded once per
process (:func:`load_point`); :func:`run_batch` then runs many realisations of it, which
is what a sweep's task is: one run costs tens of milliseconds, a task a few.

Everything here is deterministic: a row is a function of (point, realisation) alone,
whichever process computes it.
"""

from __future__ import annotations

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
from rftc.designer.spec import Spec
from rftc.verification.c_loop import c_closed_loop
from rftc.verification.cbuild import CLibrary, compile_shared
from rftc.verification.cdriver import write_driver
from rftc.verification.experiments import Experiment, detuned, experiment_signals, paper_experiment, rig_plant
from rftc.verification.metrics import run_metrics
from rftc.verification.plants import Plant
from rftc.verification.reference_loop import Signals

#: Metric columns of a row, in order; angles in degrees over the band window t ∈ [2, T].
METRICS = ("stable", "diverged", "peak_error_deg", "band_min_deg", "band_max_deg", "band_width_deg", "rms_error_deg", "roughness", "max_abs_u")
#: Columns of what a realisation drew for the sensor (its zero offset, its noise seed).
SENSOR_COLUMNS: tuple[str, ...] = ()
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

    def design(self) -> Design:
        """The design the C is generated from (detuned by f)."""
        return detuned(derive(self.spec), self.gain_factor)


def realisation_seed(base_seed: int, index: int) -> int:
    """The seed of realisation ``index``: independent streams for every (base, index)."""
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1)[0])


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
        extra = write_driver(design.name, plant.model, work)
        out = compile_shared([work / f"{design.name}.c", *extra], [work], work / f"lib{design.name}.so", ("RFTC_WITH_PLANT",))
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
            lib = CLibrary(path, point.design().name, rig_plant(point.spec).model)  # the mapping outlives the file
        _LOADED[key] = lib
    return lib


@dataclass(frozen=True)
class _Setting:
    """What every realisation of a point shares: the experiment, the plant, the signals."""

    experiment: Experiment
    plant: Plant
    signals: Signals

    @classmethod
    def of(cls, point: Point) -> _Setting:
        exp = paper_experiment(point.spec, point.experiment, point.gain_factor)
        return cls(exp, rig_plant(point.spec), experiment_signals(point.spec, exp))


def _row(setting: _Setting, lib: CLibrary, realisation: int, seed: int) -> dict[str, object]:
    exp, plant, signals = setting.experiment, setting.plant, setting.signals
    start = time.perf_counter()
    traj = c_closed_loop(lib, plant, signals)
    m = run_metrics(traj, exp.band_window, math.radians(float(exp.amplitude_deg)))
    seconds = time.perf_counter() - start
    peak = max(abs(m.band_min_deg), abs(m.band_max_deg)) if not m.diverged else math.nan
    values = {
        "stable": m.stable,
        "diverged": m.diverged,
        "peak_error_deg": peak,
        "band_min_deg": m.band_min_deg,
        "band_max_deg": m.band_max_deg,
        "band_width_deg": m.band_width_deg,
        "rms_error_deg": m.rms_error_deg,
        "roughness": m.roughness,
        "max_abs_u": m.max_abs_u,
    }
    return {"realisation": realisation, "seed": seed, **values, "certified": True, "samples": signals.samples, "seconds": seconds}


def uncertified_row(realisation: int, seed: int) -> dict[str, object]:
    """The row of a design point that is not certified Hurwitz: nothing was run."""
    values: dict[str, object] = dict.fromkeys(METRICS, math.nan)
    values.update(stable=False, diverged=False)
    return {"realisation": realisation, "seed": seed, **values, "certified": False, "samples": 0, "seconds": 0.0}


def run_batch(point: Point, shared_object: bytes | None, realisations: list[int], base_seed: int) -> list[dict[str, object]]:
    """Rows of ``realisations`` of ``point`` (one compiled C, loaded once per process)."""
    if shared_object is None:
        return [uncertified_row(k, realisation_seed(base_seed, k)) for k in realisations]
    lib = load_point(point, shared_object)
    setting = _Setting.of(point)
    return [_row(setting, lib, k, realisation_seed(base_seed, k)) for k in realisations]


def evaluate(point: Point, realisation: int, base_seed: int) -> dict[str, object]:
    """One row computed in this process alone (compile, load, run): the serial path."""
    return run_batch(point, compile_point(point), [realisation], base_seed)[0]
