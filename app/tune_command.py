"""``rftc tune``: search the design space that matters under a stated sensor (``rftc.tune``).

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
import re
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from rftc.designer.errors import EXIT_OK, SpecError
from rftc.designer.numbers import parse_number
from rftc.designer.targets import BANNER_MARK
from rftc.designer.templating import render
from rftc.document import as_context
from rftc.output import check_target, write_files
from rftc.sweep_command import add_cluster_options, check_cluster_options, read_spec_data
from rftc.sweep_plan import build_point
from rftc.sweep_stats import point_stats

OUTPUTS = ("tuned.toml", "tune.json", "runs.csv", "tune.md", "tune.html")
_SENSOR = re.compile(r"(?:encoder:(?P<bits>\d+))?(?:\+?noise:(?P<sigma>[^+]+))?")


@dataclass(frozen=True)
class SensorChoice:
    """``--sensor encoder:BITS``, ``noise:SIGMA`` or ``encoder:BITS+noise:SIGMA`` (σ in rad)."""

    bits: int | None
    sigma: str | None

    @property
    def words(self) -> str:
        parts = ([f"2^{self.bits}-count encoder"] if self.bits else []) + ([f"noise σ = {self.sigma} rad"] if self.sigma else [])
        return " with ".join(parts)

    @property
    def floor_deg(self) -> float | None:
        """Half a count in degrees, the practical floor of the peak error."""
        return 180.0 / 2**self.bits if self.bits else None

    def table(self, current: object) -> dict[str, object]:
        """The ``[rig.sensor]`` table: this sensor, keeping the spec's own delay."""
        out: dict[str, object] = {"kind": "encoder" if self.bits else "noise"}
        if self.bits:
            out["bits"] = self.bits
        if self.sigma:
            out["sigma"] = self.sigma
        if isinstance(current, dict) and "delay" in current:
            out["delay"] = current["delay"]
        return out


def parse_sensor_choice(text: str) -> SensorChoice:
    match = _SENSOR.fullmatch(text.strip())
    if not match or not (match["bits"] or match["sigma"]):
        raise SpecError("--sensor", "must be encoder:BITS, noise:SIGMA or encoder:BITS+noise:SIGMA", text)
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
    from rftc.sweep_store import format_value
    from rftc.verification.sweep_runs import METRICS, RUN_COLUMNS, SENSOR_COLUMNS

    columns = ["candidate", "gain_factor", "point", "realisation", "seed", *SENSOR_COLUMNS, *METRICS, *RUN_COLUMNS]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for cand in result.candidates:
        for gain, rows in (("1", cand.rows), ("check", cand.gain_rows)):
            for r in rows:
                writer.writerow([cand.index, gain, *(format_value(r[c]) for c in columns[2:])])
    return buf.getvalue()


def _json(result: Any, sensor: SensorChoice) -> str:
    s = result.settings
    doc = {
        "rftc": BANNER_MARK,
        "sensor": sensor.words,
        "settings": {
            "budget": s.budget,
            "realisations": s.realisations,
            "max_roughness": s.max_roughness,
            "gain_interval": [str(f) for f in s.gain_interval],
            "seed": s.seed,
            "experiment": s.experiment,
        },
        "fell_back": result.fell_back,
        "chosen": result.chosen.index,
        "runs": result.runs,
        "samples": result.samples,
        "candidates": [
            {
                "index": c.index,
                "origin": c.origin,
                "overrides": c.overrides,
                "finalist": c.finalist,
                "bounded_over_gain_interval": c.bounded_over_gain,
                **point_stats(c.rows),
            }
            for c in result.candidates
        ],
    }
    return json.dumps(doc, indent=2, default=str) + "\n"


def cmd_tune(args: argparse.Namespace) -> int:
    from rftc.sweep import SweepProgress, batch_size, dask_client, run_work
    from rftc.tune import Tuner, TuneSettings
    from rftc.tune_report import PARETO_FIGURE, pareto_figure, tune_section, tuned_toml
    from rftc.verification.experiments import paper_experiment, sample_count

    sensor = parse_sensor_choice(args.sensor)
    check_cluster_options(args)
    if args.realisations < 1:
        raise SpecError("--realisations", "must be >= 1", args.realisations)
    if args.budget < 3:
        raise SpecError("--budget", "must be >= 3 (the original, its baseline and one candidate)", args.budget)
    if args.max_roughness is not None and not (args.max_roughness > 0 and math.isfinite(args.max_roughness)):
        raise SpecError("--max-roughness", "must be a number > 0", args.max_roughness)
    text, base = read_spec_data(args.spec)
    if "rig" not in base:
        raise SpecError("rig", "is required: rftc tune runs the spec's rig with the stated sensor; add a [rig] section")
    fixed = {"rig.sensor": sensor.table(base["rig"].get("sensor"))}
    probe = build_point(0, base, fixed).spec
    samples = sample_count(paper_experiment(probe, 1).duration, probe.ts)
    out = Path(args.output)
    check_target(out, [*OUTPUTS, PARETO_FIGURE], args.force)
    settings = TuneSettings(args.budget, args.realisations, args.max_roughness, _interval(args.gain_interval), args.seed, 1)
    progress = SweepProgress(0, 0, "rftc tune")
    print(f"rftc tune: {sensor.words}, budget {args.budget} candidates, {args.realisations} realisations", file=sys.stderr)

    with dask_client(args.scheduler, args.workers) as client:

        def evaluate(work: Any) -> list[dict[str, object]]:
            rows: list[dict[str, object]] = []
            progress.total += work.runs

            def take(batch: list[dict[str, object]]) -> None:
                rows.extend(batch)
                progress.update(batch)

            run_work(client, work, take, batch_size(samples, args.realisations))
            return rows

        tuner = Tuner(base, fixed, settings, evaluate)
        result = tuner.run()
    floor = sensor.floor_deg
    digest = hashlib.sha256(text.encode()).hexdigest()
    section = tune_section(result, sensor.words, floor, tuner.big_n, base)
    context = {
        "title": f"rftc tune: {base.get('name', 'design')} for a {sensor.words}",
        "intro": [f"Spec {args.spec} (sha256 {digest[:12]}…); the tuned spec is tuned.toml."],
        "sections": as_context([section]),
        "banner_mark": BANNER_MARK,
        "spec_sha256": digest,
    }
    files: dict[str, str | bytes] = {
        "tuned.toml": tuned_toml(base, fixed, result, sensor.words, tuner.big_n),
        "tune.json": _json(result, sensor),
        "runs.csv": _runs_csv(result),
        "tune.md": render("report/report.md.jinja", template="report.md.jinja", **context),
        "tune.html": render("report/report.html.jinja", template="report.html.jinja", **context),
        PARETO_FIGURE: pareto_figure(result, floor, sensor.words),
    }
    write_files(out, files, force=args.force)
    c = result.chosen
    print(
        f"rftc tune: recommended {c.origin} candidate: median peak error {c.median('peak_error'):.3g} deg, roughness {c.median('roughness'):.3g} "
        f"(original {result.original.median('peak_error'):.3g} deg, baseline {result.baseline.median('peak_error'):.3g} deg); wrote {out / 'tuned.toml'}"
    )
    return EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune",
        help="search ι, the bandwidths, ρ and the linear-observer variant for the design that holds best with a stated sensor",
        description="Search the design space that matters under a real sensor (ι, observer and controller bandwidths, ρ, the linear "
        "observer), keep certified designs, score each by its median peak error over realisations of the sensor (subject to a roughness "
        "cap and staying bounded over a gain-factor interval) and write the tuned spec, the candidates and a report section. Never "
        "recommends a design worse than the better of the original and its linear baseline.",
    )
    p.add_argument("spec", metavar="SPEC", help="path of the TOML design spec (with a [rig] section)")
    p.add_argument("--sensor", required=True, metavar="encoder:BITS|noise:SIGMA", help="the sensor to tune for (SIGMA in rad); both: encoder:14+noise:1e-5")
    p.add_argument("--max-roughness", type=float, metavar="R", help="cap on the median torque roughness rms(Δu)/rms(u)")
    p.add_argument("--budget", type=int, default=40, metavar="N", help="candidate designs to try, original and baseline included (default 40)")
    p.add_argument("--realisations", type=int, default=8, metavar="K", help="realisations of the sensor per finalist (default 8; screening uses K/2)")
    p.add_argument("--gain-interval", default="0.85:1.2", metavar="LOW:HIGH", help="gain factors f a finalist must stay bounded at (default 0.85:1.2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search and of the realisations (default 0)")
    add_cluster_options(p)
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write (created if missing)")
    p.add_argument("--force", action="store_true", help="overwrite files in DIR that rftc did not write")
    p.set_defaults(func=cmd_tune)
