"""The Python API of every command, python-control style: plain functions over values.

Every function takes the spec as a path, a TOML string or a dict (the TOML document as
nested dicts); bad input raises ``SpecError`` (what the CLI turns into exit 2) and an
uncertified design ``CheckFailed``. The commands that write a folder (``build``, ``report``,
``sweep``, ``tune``) go through the command's own entry point, so the API and the CLI never
drift apart; ``simulate`` runs one experiment in memory and hands its traces back.

>>> import rftc
>>> d = rftc.certified_design({"name": "demo", "plant": {"order": 1, "input_gain": 1},
...     "disturbance": {"order": 1}, "controller": {"rho": "9/10", "poles": [-10]},
...     "observer": {"iota": "-2/5", "poles": [-40, -40]}, "sampling": {"period": "1e-3"}})
>>> [str(c) for c in d.c], [str(e) for e in d.ell]
(['10'], ['80', '1600'])
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rftc.designer.design import Design
from rftc.designer.errors import SpecError
from rftc.designer.spec.model import Spec, parse_spec_text

if TYPE_CHECKING:
    import control
    import pandas

SpecLike = str | os.PathLike | Mapping[str, Any] | Spec


def spec_text(spec: str | os.PathLike | Mapping[str, Any]) -> str:
    """The TOML text of ``spec``: a dict is written with tomli-w, a string holding a newline
    or ``=`` is TOML already, anything else is a path (read with the CLI's size and UTF-8 rules)."""
    if isinstance(spec, Mapping):
        import tomli_w

        try:
            return tomli_w.dumps(dict(spec))
        except TypeError as exc:
            raise SpecError("SPEC", "a dict spec must hold only TOML values (str, int, float, bool, lists, dicts)", str(exc)) from None
    if isinstance(spec, str) and ("\n" in spec or "=" in spec):
        return spec
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"spec must be a path, a TOML string or a dict, not {type(spec).__name__}")
    from rftc.designer.spec.text import read_spec_text

    return read_spec_text(spec)


@contextlib.contextmanager
def spec_path(spec: str | os.PathLike | Mapping[str, Any]) -> Iterator[str]:
    """A path the commands read ``spec`` from: the path itself, or a temporary file of the
    TOML of a string or dict (removed afterwards)."""
    if not isinstance(spec, Mapping) and not (isinstance(spec, str) and ("\n" in spec or "=" in spec)):
        if not isinstance(spec, (str, os.PathLike)):
            raise TypeError(f"spec must be a path, a TOML string or a dict, not {type(spec).__name__}")
        yield os.fspath(spec)
        return
    text = spec_text(spec)
    with tempfile.TemporaryDirectory(prefix="rftc-api-") as tmp:
        path = Path(tmp) / "spec.toml"
        path.write_text(text, encoding="utf-8")
        yield str(path)


def _spec(spec: SpecLike) -> Spec:
    return spec if isinstance(spec, Spec) else parse_spec_text(spec_text(spec), "spec")


def certified_design(spec: SpecLike, *, linear: bool = False, scalar: str | None = None, scheme: str | None = None) -> Design:
    """Parse (a path, TOML string, dict or Spec), derive and certify a single-joint design;
    ``linear``: its GPIO/GPI baseline. See ``rftc.pipeline.certified_design``."""
    from rftc.pipeline import certified_design as certified

    return certified(_spec(spec), linear=linear, scalar=scalar, scheme=scheme)


def _command(name: str, argv: Sequence[str]) -> int:
    """Run ``rftc NAME ARGV`` through the command's own entry point, in this process; its
    errors are raised (SpecError, CheckFailed), its exit code returned."""
    from rftc.cli import build_parser

    try:
        args = build_parser().parse_args([name, *argv])
    except SystemExit as exc:  # argparse already said why on stderr
        raise ValueError(f"rftc {name}: bad arguments {list(argv)!r}") from exc
    func = args.func
    code: int = func(args)
    return code


@dataclass(frozen=True)
class Folder:
    """What a command wrote: its folder and exit code (0; 1 when a verification check failed)."""

    path: Path
    exit_code: int

    @property
    def passed(self) -> bool:
        return self.exit_code == 0

    @property
    def results(self) -> dict[str, Any]:
        """results.json, parsed (a build or report)."""
        return json.loads((self.path / "results.json").read_text(encoding="utf-8"))

    def traces(self) -> pandas.DataFrame:
        """Every run's time series (``traces.parquet``) as a DataFrame."""
        return read_traces(self.path)

    def _repr_html_(self) -> str:
        from html import escape

        files = sorted(p.relative_to(self.path).as_posix() for p in self.path.rglob("*") if p.is_file() and ".rftc" not in p.as_posix())
        head = escape(str(self.path))
        report = self.path / "report.html"
        link = f' · <a href="{escape(report.as_posix())}">report.html</a>' if report.exists() else ""
        return f"<p><b>{head}</b> (exit {self.exit_code}){link}</p><p>{escape(', '.join(files[:40]))}{' …' if len(files) > 40 else ''}</p>"


def _common(output: str | os.PathLike, force: bool) -> list[str]:
    return ["-o", os.fspath(output), *(["--force"] if force else [])]


def build(
    spec: str | os.PathLike | Mapping[str, Any],
    output: str | os.PathLike,
    *,
    force: bool = False,
    sensor_realisations: int | None = None,
    period_study: bool = False,
    traces: bool = True,
) -> Folder:
    """``rftc build``: design, C, verification, experiments, report and (unless not ``traces``)
    traces.parquet into ``output``."""
    return _report_like("build", spec, output, force, sensor_realisations, period_study, traces)


def report(
    spec: str | os.PathLike | Mapping[str, Any],
    output: str | os.PathLike,
    *,
    force: bool = False,
    sensor_realisations: int | None = None,
    period_study: bool = False,
    traces: bool = True,
) -> Folder:
    """``rftc report``: ``build`` without the C."""
    return _report_like("report", spec, output, force, sensor_realisations, period_study, traces)


def _report_like(name: str, spec, output, force: bool, realisations: int | None, period_study: bool, traces: bool) -> Folder:
    argv = _common(output, force) + ([] if traces else ["--no-traces"])
    if realisations is not None:
        argv += ["--sensor-realisations", str(realisations)]
    if period_study:
        argv.append("--period-study")
    with spec_path(spec) as path:
        code = _command(name, [path, *argv])
    return Folder(Path(output), code)


def sweep(
    spec: str | os.PathLike | Mapping[str, Any],
    output: str | os.PathLike,
    vary: Sequence[str],
    *,
    set: Sequence[str] = (),  # noqa: A002 - the CLI's --set
    realisations: int = 1,
    samples: int = 0,
    seed: int = 0,
    experiment: int = 1,
    resume: bool = False,
    force: bool = False,
    workers: int | None = None,
) -> pandas.DataFrame:
    """``rftc sweep``: ``vary`` and ``set`` are the CLI's ``KEY=VALUES`` strings; returns the
    table of runs (one row per run, as ``runs.csv``)."""
    argv = [a for key in vary for a in ("--vary", key)] + [a for key in set for a in ("--set", key)]
    argv += ["--realisations", str(realisations), "--samples", str(samples), "--seed", str(seed), "--experiment", str(experiment)]
    argv += [*(["--resume"] if resume else []), *(["--workers", str(workers)] if workers else []), *_common(output, force)]
    with spec_path(spec) as path:
        _command("sweep", [path, *argv])
    import pandas as pd

    return pd.read_csv(Path(output) / "runs.csv")


def tune(
    spec: str | os.PathLike | Mapping[str, Any],
    output: str | os.PathLike,
    sensor: str,
    *,
    budget: int | None = None,
    max_roughness: float | None = None,
    realisations: int | None = None,
    seed: int = 0,
    force: bool = False,
    extra: Sequence[str] = (),
) -> Folder:
    """``rftc tune`` through its command entry point (whatever its internals): ``sensor`` as
    the CLI's ``encoder:BITS`` / ``noise:SIGMA``; ``extra``: further CLI options."""
    if not isinstance(sensor, str):
        raise TypeError(f"sensor must be a string such as 'encoder:14', not {type(sensor).__name__}")
    argv = ["--sensor", sensor, "--seed", str(seed)]
    argv += [*(["--budget", str(budget)] if budget is not None else []), *(["--max-roughness", str(max_roughness)] if max_roughness is not None else [])]
    argv += [*(["--realisations", str(realisations)] if realisations is not None else []), *extra, *_common(output, force)]
    with spec_path(spec) as path:
        code = _command("tune", [path, *argv])
    return Folder(Path(output), code)


def read_traces(folder: str | os.PathLike) -> pandas.DataFrame:
    """``FOLDER/traces.parquet`` as a DataFrame (columns in ``rftc.reporting.traces``)."""
    import pandas as pd

    return pd.read_parquet(Path(folder) / "traces.parquet")


def simulate(
    spec: SpecLike | Design,
    experiment: int = 1,
    *,
    gain_factor: float | Fraction = 1,
    encoder_bits: int | None = None,
    comparison: bool = True,
    as_xarray: bool = False,
) -> Any:
    """One of the paper's experiments (1, 2 or 3) on the spec's rig, for the design and (when
    ``comparison``) the design it is compared with, in memory. Returns the traces as a
    pandas DataFrame (the columns of ``traces.parquet``), or as an xarray Dataset indexed by
    (role, t) when ``as_xarray``."""
    from rftc.reporting.traces import table
    from rftc.verification.experiments import paper_experiment, run_experiment
    from rftc.verification.studies.suite import with_encoder

    _gain_factor(gain_factor)
    if encoder_bits is not None and (isinstance(encoder_bits, bool) or not isinstance(encoder_bits, int) or not 2 <= encoder_bits <= 40):
        raise ValueError(f"encoder_bits must be an integer in 2..40 (as rig.sensor.bits), e.g. 16, not {encoder_bits!r}")
    design = spec if isinstance(spec, Design) else certified_design(spec)
    exp = paper_experiment(design.spec, experiment, Fraction(gain_factor).limit_denominator(10**9))
    key = f"experiment{experiment}" + (f"_f{float(gain_factor):g}" if experiment == 3 else "")
    runs = []
    for role, d in (("design", design), *((("comparison", design.baseline()),) if comparison else ())):
        run = with_encoder(d, encoder_bits) if encoder_bits is not None else d
        runs.append((key, role, d.name, run_experiment(run, exp)))
    frame = table(runs).to_pandas()
    for col in ("experiment", "role", "design"):
        frame[col] = frame[col].astype(str)
    if not as_xarray:
        return frame
    return frame.drop(columns=["experiment", "design", "joint"]).set_index(["role", "t"]).to_xarray()


def _gain_factor(value: object) -> None:
    """A gain factor f must be a finite number > 0 (0 divided by zero: attack round 2)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, Fraction)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"gain_factor must be a finite number > 0, e.g. 1, not {value!r}")


def linear_baseline(spec: SpecLike | Design, gain_factor: float = 1.0) -> control.StateSpace:
    """The linear GPIO/GPI baseline (eq. 21) as a discrete python-control StateSpace from the
    measurement y to −u (negative feedback), sample time Ts, built with ψ0/``gain_factor``."""
    from rftc.verification.studies.linear_check import controller

    _gain_factor(gain_factor)
    design = spec if isinstance(spec, Design) else certified_design(spec)
    return controller(design.baseline() if not design.is_linear else design, gain_factor)


def linear_plant(spec: SpecLike | Design, sampled: bool = True) -> control.StateSpace:
    """The spec's rig linearised about its operating point (``verification.linear_check``);
    ZOH-sampled at Ts unless ``sampled`` is False."""
    from rftc.verification.studies.linear_check import linear_plant as continuous
    from rftc.verification.studies.linear_check import sampled_plant

    design = spec if isinstance(spec, Design) else certified_design(spec)
    return sampled_plant(design.spec) if sampled else continuous(design.spec)


def linearised_loop(spec: SpecLike | Design, gain_factor: float = 1.0) -> control.StateSpace:
    """The baseline's sampled closed loop on the linearised rig (``control.feedback`` of the
    sampled plant and ``linear_baseline``): its poles are those the report's linear
    prediction of the stable f-interval checks against the unit circle."""
    import control as ct

    return ct.feedback(linear_plant(spec), linear_baseline(spec, gain_factor))


__all__ = [
    "Folder",
    "build",
    "certified_design",
    "linear_baseline",
    "linear_plant",
    "linearised_loop",
    "read_traces",
    "report",
    "simulate",
    "spec_text",
    "sweep",
    "tune",
]
