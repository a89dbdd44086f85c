"""``rftc tune``: search the design space that matters under a stated sensor (``rftc.tuning.search``).

Writes into DIR: ``tuned.toml`` (the recommended spec, commented), ``tune.json`` (every
candidate with its statistics), ``runs.csv`` (every run), ``tune.md``/``tune.html`` (the
report section) and ``figures/tune_pareto.png``. Nothing is written before the search
has finished; a bad argument is one line and exit 2.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import os
import re
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from rftc.commands.sweep import add_cluster_options, check_cluster_options, read_spec_data
from rftc.designer.errors import EXIT_OK, SpecError
from rftc.designer.numbers import format_fraction, parse_number
from rftc.designer.targets import BANNER_MARK
from rftc.designer.templating import render
from rftc.output.writer import check_target, write_files
from rftc.reporting.document import as_context
from rftc.sweeps.plan import build_point
from rftc.tuning.families import FAMILIES

OUTPUTS = ("tuned.toml", "tuned-linear.toml", "tune.json", "runs.csv", "tune.md", "tune.html")
DB_FILE = "tune.db"  # the Optuna studies (SQLite), written as the search goes: what --resume continues
_SENSOR = re.compile(r"(?:encoder:(?P<bits>\d+))?(?:\+?noise:(?P<sigma>[^+]+))?")


@dataclass(frozen=True)
class SensorChoice:
    """``--sensor encoder:BITS``, ``noise:SIGMA`` or ``encoder:BITS+noise:SIGMA`` (σ in rad)."""

    bits: int | None
    sigma: str | None

    @property
    def words(self) -> str:
        parts = ([f"2^{self.bits}-count encoder"] if self.bits else []) + ([f"noise σ = {self.sigma} rad"] if self.sigma else [])
        return " with ".join(parts) or "ideal sensor"

    @property
    def floor_deg(self) -> float | None:
        """Half a count in degrees, the practical floor of the peak error."""
        return 180.0 / 2**self.bits if self.bits else None

    def table(self, current: object) -> dict[str, object]:
        """The ``[rig.sensor]`` table: this sensor, keeping the spec's own delay."""
        out: dict[str, object] = {"kind": "encoder" if self.bits else "noise" if self.sigma else "ideal"}
        if self.bits:
            out["bits"] = self.bits
        if self.sigma:
            out["sigma"] = self.sigma
        if isinstance(current, dict) and "delay" in current:
            out["delay"] = current["delay"]
        return out


def parse_sensor_choice(text: str) -> SensorChoice:
    if text.strip() == "ideal":
        return SensorChoice(None, None)
    match = _SENSOR.fullmatch(text.strip())
    if not match or not (match["bits"] or match["sigma"]):
        raise SpecError("--sensor", "must be encoder:BITS, noise:SIGMA, encoder:BITS+noise:SIGMA or ideal", text[:40] + ("…" if len(text) > 40 else ""))
    if match["bits"] and len(match["bits"].lstrip("0")) > 2:  # int() of thousands of digits is an error of its own
        raise SpecError("--sensor", "BITS must be in 2..40", f"{match['bits'][:20]}…" if len(match["bits"]) > 20 else match["bits"])
    bits = int(match["bits"]) if match["bits"] else None
    if bits is not None and not 2 <= bits <= 40:
        raise SpecError("--sensor", "BITS must be in 2..40", bits)
    if match["sigma"] and parse_number(match["sigma"], "--sensor") <= 0:
        raise SpecError("--sensor", "SIGMA must be > 0", match["sigma"])
    return SensorChoice(bits, match["sigma"])


def _interval(text: str) -> tuple[Fraction, Fraction]:
    lo, sep, hi = text.partition(":")
    if not sep:
        raise SpecError("--gain-interval", "must be LOW:HIGH", text)
    low, high = parse_number(lo, "--gain-interval"), parse_number(hi, "--gain-interval")
    if not 0 < low < 1 < high:
        raise SpecError("--gain-interval", "must have 0 < LOW < 1 < HIGH", text)
    return low, high


def _runs_csv(result: Any) -> str:
    from rftc.sweeps.store import format_value
    from rftc.verification.studies.sweep_runs import METRICS, RUN_COLUMNS, SENSOR_COLUMNS

    columns = ["family", "trial", "stage", "gain_factor", "scenario", "realisation", "seed", *SENSOR_COLUMNS, *METRICS, *RUN_COLUMNS]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    designs = [d for f in FAMILIES for d in result.trials[f]] + [result.given, result.baseline]
    for d in designs:
        stages = [("search", "1", d.rows), ("fresh", "1", d.fresh), *(("fresh", g, rows) for g, rows in d.gain_rows.items())]
        for stage, gain, rows in stages:
            for r in rows:
                writer.writerow([d.family, d.number, stage, gain, r.get("scenario", ""), *(format_value(r[c]) for c in columns[5:])])
    return buf.getvalue()


def _design_json(d: Any) -> dict[str, Any]:
    return {
        "family": d.family,
        "trial": d.number,
        "params": d.params,
        "overrides": d.overrides,
        # the worst case over the uncertainty set per realisation, as the choice and the verdict
        "search": d.stats(),
        "fresh": d.stats(True) if d.fresh else None,
        "bounded_over_gain_interval": d.bounded_over_gain,
    }


def _json(result: Any, sensor: SensorChoice, warnings: list[str]) -> str:
    from rftc.tuning.search import fresh_seed  # the tuner loads the sweep engine and CasADi: not at the CLI's start

    s = result.settings
    v = result.verdict
    doc = {
        "rftc": BANNER_MARK,
        "sensor": sensor.words,
        "settings": {
            "budget": s.budget,
            "realisations": s.realisations,
            "fresh_realisations": s.fresh_realisations,
            "fresh_seed": fresh_seed(s.seed),
            "max_roughness": s.max_roughness,
            "gain_interval": [str(f) for f in s.gain_interval],
            "seed": s.seed,
            "experiment": s.experiment,
        },
        "bounds": {f: result.bounds.words(f) for f in FAMILIES},
        "verdict": {"winner": v.winner, "recommended": v.recommended, "ratio_linear_over_ft": v.ratio, "q1": v.q1, "q3": v.q3},
        "edge_warnings": warnings,
        "uncertainty_set": result.scenarios,
        "chosen": {f: _design_json(result.chosen[f]) for f in FAMILIES},
        "given": _design_json(result.given),
        "paper_baseline": _design_json(result.baseline),
        "fronts": {f: [_design_json(d) for d in result.fronts[f]] for f in FAMILIES},
        "trials": {f: [_design_json(d) for d in result.trials[f]] for f in FAMILIES},
        "runs": result.runs,
        "samples": result.samples,
    }
    return json.dumps(doc, indent=2, default=str) + "\n"


SQLITE_HEAD = b"SQLite format 3\x00"


def _head(path: Path) -> bytes:
    try:
        with path.open("rb") as handle:
            return handle.read(len(SQLITE_HEAD))
    except OSError:
        return b""


def uncertainty_set(base: dict[str, Any], inertia: str | None, friction: str | None) -> list[dict[str, object]] | None:
    """The scenarios of ``--inertia-ratio LOW:HIGH`` and ``--friction LOW:HIGH``: every corner of
    the ranges and the spec's own plant, as rig overrides; None when neither is given."""
    if inertia is None and friction is None:
        return None
    rig = base["rig"]
    kind = rig.get("kind", "manipulator")
    if kind not in ("manipulator",):
        raise SpecError("--inertia-ratio" if inertia else "--friction", f"takes the manipulator rig for now (this spec's rig is {kind})")
    ratios = [None] if inertia is None else list(_range(inertia, "--inertia-ratio"))
    scales = [None] if friction is None else list(_range(friction, "--friction"))
    out: list[dict[str, object]] = [{}]  # the spec's own plant: an interior point
    for r in ratios:
        for f in scales:
            scen: dict[str, object] = {}
            if r is not None:
                scen["rig.inertia_ratio"] = format_fraction(r)
            if f is not None:
                for key in ("viscous", "coulomb"):
                    scen[f"rig.{key}"] = format_fraction(parse_number(rig.get(key, 0), f"rig.{key}") * f)
            out.append(scen)
    return out


def _range(text: str, field: str) -> tuple[Fraction, Fraction]:
    lo, sep, hi = text.partition(":")
    if not sep:
        raise SpecError(field, "must be LOW:HIGH", text[:40])
    low, high = parse_number(lo, field), parse_number(hi, field)
    if not 0 < low < high or high > 100:
        raise SpecError(field, "must have 0 < LOW < HIGH <= 100", text[:40])
    return low, high


def _check_seed(seed: int) -> None:
    if not 0 <= seed < 2**32:
        raise SpecError("--seed", "must be an integer in 0..2^32-1", seed)


def cmd_tune(args: argparse.Namespace) -> int:
    from rftc.sweeps.engine import batch_size, dask_client, default_workers, run_work
    from rftc.tuning.progress import PhaseProgress
    from rftc.tuning.report import PARETO_FIGURE, article, edge_warnings, pareto_figure, tune_section, tuned_toml
    from rftc.tuning.search import Tuner, TuneSettings
    from rftc.verification.experiments import paper_experiment, sample_count

    sensor = parse_sensor_choice(args.sensor)
    check_cluster_options(args)
    _check_seed(args.seed)
    for name, value, most in (
        ("--realisations", args.realisations, 1000),
        ("--fresh-realisations", args.fresh_realisations, 1000),
        ("--budget", args.budget, 10_000),
    ):
        if not 1 <= value <= most:
            raise SpecError(name, f"must be in 1..{most}", value)
    if args.budget < 4:
        raise SpecError("--budget", "must be >= 4 trials per family", args.budget)
    if not (args.max_roughness > 0 and math.isfinite(args.max_roughness)):
        raise SpecError("--max-roughness", "must be a number > 0", args.max_roughness)
    gain_interval = _interval(args.gain_interval)
    text, base = read_spec_data(args.spec)
    if "rig" not in base:
        raise SpecError("rig", "is required: rftc tune runs the spec's rig with the stated sensor; add a [rig] section")
    if "joints" in base.get("plant", {}):
        raise SpecError("plant.joints", "a multi-joint spec: rftc tune takes single-joint specs for now")
    fixed = {"rig.sensor": sensor.table(base["rig"].get("sensor"))}
    scenarios = uncertainty_set(base, args.inertia_ratio, args.friction)
    for scen in scenarios or []:
        build_point(0, base, {**fixed, **scen})  # every plant of the set must be a valid rig
    probe = build_point(0, base, fixed).spec
    samples = sample_count(paper_experiment(probe, 1).duration, probe.ts)
    out = Path(args.output)
    db = out / DB_FILE
    check_target(out, [DB_FILE], True)
    if os.path.lexists(db) and not db.is_file():
        raise SpecError("--output", "holds something other than a file where rftc writes tune.db", db)
    if db.is_file() and _head(db) not in (SQLITE_HEAD, b""):
        raise SpecError("--output", "holds a tune.db that is not an SQLite file rftc wrote; remove it or use a new --output", db)
    if args.resume and not db.is_file():
        raise SpecError("--resume", f"{out} holds no {DB_FILE} to resume; run without --resume first", str(out))
    if db.is_file() and not args.resume and not args.force:
        raise SpecError("--output", "holds a tune (tune.db); pass --resume to continue it or --force to start again", db)
    # beside a tune's tune.db every output is the tune's own (runs.csv has no room for a banner)
    check_target(out, [*OUTPUTS, PARETO_FIGURE], args.force or db.is_file())
    digest = hashlib.sha256(text.encode()).hexdigest()
    plan = {
        "spec_sha256": digest,
        "sensor": args.sensor,
        "realisations": args.realisations,
        "max_roughness": args.max_roughness,
        "seed": args.seed,
        "experiment": 1,
        "scenarios": scenarios,
    }
    workers = args.workers or default_workers()
    settings = TuneSettings(args.budget, args.realisations, args.fresh_realisations, args.max_roughness, gain_interval, args.seed, max(2, 2 * workers))
    out.mkdir(parents=True, exist_ok=True)
    if db.exists() and args.force and not args.resume:
        db.unlink()
    progress = PhaseProgress("rftc tune")
    print(
        f"rftc tune: {sensor.words}, {args.budget} trials per family (finite-time, linear) × {args.realisations} realisations, "
        f"fronts re-run on {args.fresh_realisations} fresh realisations",
        file=sys.stderr,
    )

    with dask_client(args.scheduler, args.workers) as client:

        def evaluate(work: Any) -> list[dict[str, object]]:
            rows: list[dict[str, object]] = []

            def take(batch: list[dict[str, object]]) -> None:
                rows.extend(batch)
                progress.rows(len(batch))

            run_work(client, work, take, batch_size(samples, max(len(v) for v in work.pending.values())))
            return rows

        tuner = Tuner(base, fixed, settings, evaluate, f"sqlite:///{db.resolve()}", plan, args.resume, scenarios)
        result = tuner.run(progress)
        progress.close()
    floor = sensor.floor_deg
    warnings = edge_warnings(result)
    section = tune_section(result, sensor.words, floor)
    context = {
        "title": f"rftc tune: {base.get('name', 'design')} for {article(sensor.words)}",
        "intro": [f"Spec {args.spec} (sha256 {digest[:12]}…); the recommended spec is tuned.toml, the best linear design tuned-linear.toml."],
        "sections": as_context([section]),
        "banner_mark": BANNER_MARK,
        "spec_sha256": digest,
    }
    v = result.verdict
    files: dict[str, str | bytes] = {
        "tuned.toml": tuned_toml(result, base, fixed, sensor.words, v.recommended),
        "tuned-linear.toml": tuned_toml(result, base, fixed, sensor.words, "linear"),
        "tune.json": _json(result, sensor, warnings),
        "runs.csv": _runs_csv(result),
        "tune.md": render("report/report.md.jinja", template="report.md.jinja", **context),
        "tune.html": render("report/report.html.jinja", template="report.html.jinja", **context),
        PARETO_FIGURE: pareto_figure(result, floor, sensor.words),
    }
    write_files(out, files, force=True)
    for w in warnings:
        print(f"rftc tune: warning: {w}", file=sys.stderr)
    ft, lin = result.chosen["finite-time"], result.chosen["linear"]
    print(f"rftc tune: {v.words(ft, lin, args.max_roughness)}")
    print(f"rftc tune: wrote {out / 'tuned.toml'} ({v.recommended}) and {out / 'tuned-linear.toml'} in {progress.seconds:.0f} s ({result.runs} runs)")
    return EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune",
        help="tune the finite-time and the linear family for a stated sensor, with the same budget, and say which wins",
        description="Search two families for a stated sensor with the same budget on Optuna (multi-objective TPE, then local grids in the two "
        "bandwidths around the best at the roughness cap): the finite-time "
        "family (ι, ρ, the observer's and controller's bandwidths and dampings, κ_o, the disturbance order m) and the linear family "
        "(ι = 0, ρ = 1, the same parameters), over bounds derived from Ts and the sensor. Each family's best few are run on more realisations "
        "before the choice; each family's Pareto front of median peak "
        "error against median roughness is re-run on fresh realisations; the verdict says which family wins at the roughness cap, "
        "and recommends the simpler linear design unless finite time wins beyond the spread. Writes tuned.toml (the recommendation), "
        "tuned-linear.toml, tune.json, runs.csv, tune.md/html and figures/tune_pareto.png; tune.db holds the studies for --resume.",
    )
    p.add_argument("spec", metavar="SPEC", help="path of the TOML design spec (with a [rig] section)")
    p.add_argument(
        "--sensor", required=True, metavar="encoder:BITS|noise:SIGMA|ideal", help="the sensor to tune for (SIGMA in rad); both: encoder:14+noise:1e-5"
    )
    p.add_argument("--max-roughness", type=float, default=0.35, metavar="R", help="cap on the median torque roughness rms(Δu)/rms(u) (default 0.35)")
    p.add_argument("--budget", type=int, default=40, metavar="N", help="trials per family (default 40; the same for both)")
    p.add_argument("--realisations", type=int, default=4, metavar="K", help="realisations of the sensor per trial (default 4)")
    p.add_argument("--fresh-realisations", type=int, default=8, metavar="K", help="fresh realisations per front point re-run (default 8)")
    p.add_argument("--gain-interval", default="0.85:1.2", metavar="LOW:HIGH", help="gain factors f the chosen designs are run at (default 0.85:1.2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search and of the realisations (default 0)")
    p.add_argument("--inertia-ratio", metavar="LOW:HIGH", help="robust tuning: the true inertia M/M0 over [LOW, HIGH] (e.g. 0.5:2); scores are worst cases")
    p.add_argument("--friction", metavar="LOW:HIGH", help="robust tuning: the rig's viscous and Coulomb friction times a factor in [LOW, HIGH]")
    add_cluster_options(p)
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write (created if missing)")
    p.add_argument("--resume", action="store_true", help="continue the tune in DIR (its tune.db) up to --budget")
    p.add_argument("--force", action="store_true", help="start again in a DIR that holds a tune, and overwrite files rftc did not write")
    p.set_defaults(func=cmd_tune)
