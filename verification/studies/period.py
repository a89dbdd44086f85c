"""The sample-period study: experiment 1 at each Ts of :data:`PERIODS`, per scheme, C in the loop.

For each variant of :data:`VARIANTS` (the design's finite-time observer with each scheme,
and its linear baseline with forward and backward Euler) the spec is derived again at
each Ts, its C generated and compiled, and run around the rig in experiment 1 with the
ideal sensor (the paper's 5°, 1 Hz offload on the manipulator). Per run: the peak
tracking error (in the output channel's display unit) and the input's roughness
rms(Δu)/rms(u) over the band window, and whether the run stays "in the band":
finite, with the error below the reference amplitude over the window (the stability
criterion of ``rftc.verification.studies.metrics``).

Cost. The loops run in C (about 1e6 samples/s); what costs is compiling 35 controllers.
The plant's C (Ts is one of its parameters, not its structure) is generated and compiled
once; each controller is compiled with its driver as one translation unit, two at a time.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.errors import CheckFailed, SpecError
from rftc.verification.experiments import Experiment, experiment_signals, paper_experiment, rig_plant
from rftc.verification.harness.build import CLibrary, compile_shared, law_after_observe
from rftc.verification.harness.driver import DRIVER_BASENAME, PLANT_BASENAME, driver_source, write_plant_c
from rftc.verification.harness.loop import c_closed_loop
from rftc.verification.studies.metrics import run_metrics

#: The sample periods of the study, s.
PERIODS = tuple(Fraction(v) for v in ("1e-4", "2e-4", "5e-4", "1e-3", "2e-3", "3e-3", "5e-3"))
#: (label, codegen.scheme, the linear baseline?) of each column.
VARIANTS = (
    ("finite-time, euler", "euler", False),
    ("finite-time, rk4", "rk4", False),
    ("finite-time, implicit", "implicit", False),
    ("baseline, euler", "euler", True),
    ("baseline, implicit", "implicit", True),
)


@dataclass(frozen=True)
class PeriodRun:
    """One variant at one Ts; ``peak``/``roughness`` are None when it diverged or was not run.
    ``peak`` is in the display unit of the rig's output channel (degrees for the manipulator)."""

    variant: str
    ts: Fraction
    peak: float | None
    roughness: float | None
    in_band: bool
    note: str = ""


@dataclass(frozen=True)
class PeriodStudy:
    runs: tuple[PeriodRun, ...]
    experiment: Experiment
    seconds: float

    def run(self, variant: str, ts: Fraction) -> PeriodRun:
        return next(r for r in self.runs if r.variant == variant and r.ts == ts)

    def largest_in_band(self, variant: str) -> Fraction | None:
        """The largest Ts of the grid up to which every run of ``variant`` stays in the band."""
        last = None
        for ts in sorted({r.ts for r in self.runs}):
            if not self.run(variant, ts).in_band:
                break
            last = ts
        return last


def variant_design(design: Design, scheme: str, linear: bool, ts: Fraction) -> Design:
    """``design`` (or its baseline) with ``scheme`` at period ``ts``."""
    spec = dataclasses.replace(design.spec, ts=ts, codegen=dataclasses.replace(design.spec.codegen, scheme=scheme))
    return derive(spec.linear_baseline() if linear else spec)


def _plant_object(work: Path, design: Design) -> Path:
    """The CasADi plant of the rig, compiled once to a position-independent object."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise CheckFailed("no C compiler (cc) found on PATH")
    source = write_plant_c(rig_plant(design.spec).model, work)
    obj = work / f"{PLANT_BASENAME}.o"
    subprocess.run([cc, "-O2", "-std=c99", "-fPIC", "-c", str(source), "-o", str(obj)], check=True, capture_output=True)
    return obj


def _library(design: Design, folder: Path, plant_obj: Path) -> CLibrary:
    """Controller and driver as one translation unit, linked with the plant object."""
    folder.mkdir()
    for name, text in generate_files(design).items():
        (folder / name).write_text(text)
    model = rig_plant(design.spec).model
    (folder / f"{DRIVER_BASENAME}.c").write_text(driver_source(design.name, model))
    unit = folder / "unit.c"
    unit.write_text(f'#include "{design.name}.c"\n#include "{DRIVER_BASENAME}.c"\n')
    after = law_after_observe(design)
    defines = ("RFTC_WITH_PLANT", *(("RFTC_LAW_AFTER_OBSERVE",) if after else ()))
    out = compile_shared([unit, plant_obj], [folder, plant_obj.parent], folder / f"lib{design.name}.so", defines)
    return CLibrary(out, design.name, model, after)


def _measure(design: Design, label: str, scheme: str, linear: bool, ts: Fraction, work: Path, plant_obj: Path) -> PeriodRun:
    try:
        variant = variant_design(design, scheme, linear, ts)
        lib = _library(variant, work / f"{scheme}_{int(linear)}_{ts.numerator}_{ts.denominator}", plant_obj)
    except SpecError as err:  # e.g. a design whose implicit solve needs too many iterations
        return PeriodRun(label, ts, None, None, False, f"not generated: {err}")
    exp = paper_experiment(variant.spec, 1)
    traj = c_closed_loop(lib, rig_plant(variant.spec), experiment_signals(variant.spec, exp))
    m = run_metrics(traj, exp.band_window, exp.amplitude_model, exp.channel)
    if m.diverged:
        return PeriodRun(label, ts, None, None, False, "diverged")
    return PeriodRun(label, ts, max(abs(m.band_min), abs(m.band_max)), m.roughness, m.stable)


def run_period_study(design: Design, periods: tuple[Fraction, ...] = PERIODS, jobs: int = 2) -> PeriodStudy:
    """Every variant at every period; ``jobs`` compiles and runs at a time."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rftc-periods-") as tmp:
        work = Path(tmp)
        plant_obj = _plant_object(work, design)
        tasks = [(label, scheme, linear, ts) for label, scheme, linear in VARIANTS for ts in periods]
        with ThreadPoolExecutor(jobs) as pool:
            runs = list(pool.map(lambda t: _measure(design, *t, work, plant_obj), tasks))
    return PeriodStudy(tuple(runs), paper_experiment(design.spec, 1), time.perf_counter() - start)
