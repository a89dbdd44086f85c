"""``rftc sweep``: many runs of the rig with the generated C in the loop, on a Dask cluster.

Writes into DIR, as it goes: ``sweep.json`` (the plan, first), ``runs.csv`` (one row per
run: the point, its swept values, the realisation and its seed, the metrics), and at the
end ``summary.json`` (median, quartiles and range per point), ``runs.parquet`` (runs.csv's table in
Parquet) and ``figures/``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rftc.designer.errors import EXIT_OK, SpecError
from rftc.designer.spec.model import parse_spec_text
from rftc.designer.spec.text import parse_toml, read_spec_text
from rftc.designer.targets import BANNER_MARK
from rftc.output.writer import write_files
from rftc.sweeps.plan import Axis, PointSpec, build_point, parse_set, parse_vary, point_overrides
from rftc.sweeps.stats import by_point, point_stats

ROW_TAIL = ("realisation", "seed")


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--workers``: where the runs of ``rftc sweep`` and ``rftc tune`` go
    (``rftc.sweeps.engine.dask_client``); check them with :func:`check_cluster_options`."""
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: every core)")


#: LocalCluster worker processes: each is a Python process of ~150 MB.
MAX_WORKERS = 256


def check_cluster_options(args: argparse.Namespace) -> None:
    """SpecError (exit 2) for ``--workers`` outside 1..MAX_WORKERS, before anything runs
    (``dask_client`` would read 0 as "every core"), and for a ``--scheduler`` that is not a
    Dask scheduler answering within a bounded time (``rftc.sweeps.scheduler``)."""
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise SpecError("--workers", f"must be in 1..{MAX_WORKERS}", args.workers)
    if args.scheduler is not None:
        from rftc.sweeps.scheduler import probe_scheduler

        probe_scheduler(args.scheduler)


#: Runs one sweep may make (points × realisations): a day of runs on a large cluster, and a
#: runs.csv of about 300 MB. --realisations alone is bounded by it too; docs/limits.md.
MAX_RUNS = 1_000_000
#: --seed: NumPy's SeedSequence takes any integer >= 0; 64 bits are kept in sweep.json.
MAX_SEED = 2**64 - 1


def check_budget(args: argparse.Namespace) -> None:
    """SpecError (exit 2) for --realisations, --seed, --samples or --batch out of range, before
    any work: a negative seed is SeedSequence's ValueError, 1e9 realisations a MemoryError."""
    if not 1 <= args.realisations <= MAX_RUNS:
        raise SpecError("--realisations", f"must be in 1..{MAX_RUNS}", args.realisations)
    if not 0 <= args.seed <= MAX_SEED:
        raise SpecError("--seed", "must be in 0..2^64-1", args.seed)
    if args.samples < 0:
        raise SpecError("--samples", "must be >= 0", args.samples)
    if args.batch is not None and not 1 <= args.batch <= MAX_RUNS:
        raise SpecError("--batch", f"must be in 1..{MAX_RUNS}", args.batch)


def row_check(points: list[PointSpec], keys: list[str], realisations: int, seed: int) -> Callable[[dict[str, object]], str | None]:
    """The rules a runs.csv row must meet to be resumed into this plan (``RunStore``): its
    point and realisation in range, its swept values the point's, its seed the one this
    plan's --seed gives that realisation, and no (point, realisation) twice."""
    from rftc.sweeps.store import format_value
    from rftc.verification.studies.sweep_runs import realisation_seed

    seen: set[tuple[int, int]] = set()

    def check(row: dict[str, object]) -> str | None:
        point, realisation = row["point"], row["realisation"]
        assert isinstance(point, int) and isinstance(realisation, int)
        if not 0 <= point < len(points):
            return f"point {point} is not in this plan (0..{len(points) - 1})"
        if not 0 <= realisation < realisations:
            return f"realisation {realisation} is not in this plan (0..{realisations - 1})"
        if (point, realisation) in seen:
            return f"point {point}, realisation {realisation} is there twice"
        seen.add((point, realisation))
        for key in keys:
            planned = format_value(points[point].overrides.get(key, ""))
            if row[key] != planned:
                return f"{key} = {str(row[key])[:40]!r}, but this plan's point {point} has {planned!r}"
        if row["seed"] != realisation_seed(seed, realisation):
            return f"seed {row['seed']} is not the one --seed {seed} gives realisation {realisation}"
        return None

    return check


def read_spec_data(path: str) -> tuple[str, dict[str, Any]]:
    """The spec's text and TOML data; SpecError when it cannot be read or is not a valid spec."""
    text = read_spec_text(path)
    parse_spec_text(text, str(path))  # the spec itself must be valid before any point is made
    return text, parse_toml(text, str(path))


def plan_points(base: dict[str, Any], axes: list[Axis], sets: list[tuple[str, object]], samples: int, seed: int, realisations: int = 1) -> list[PointSpec]:
    """Every design point of the sweep, each parsed and validated; SpecError before any is
    parsed when the points × ``realisations`` exceed ``MAX_RUNS`` (parsing 60,000 listed
    points took minutes before the bound was checked: attack round 2)."""
    fixed = dict(sets)
    plan = list(point_overrides(axes, samples, seed))
    if len(plan) * realisations > MAX_RUNS:
        raise SpecError(
            "--realisations",
            f"the sweep would make {len(plan)} points × {realisations} realisations = {len(plan) * realisations} runs; at most {MAX_RUNS}",
        )
    return [build_point(i, base, {**fixed, **o}) for i, o in enumerate(plan)]


def columns(axes: list[Axis]) -> tuple[str, ...]:
    from rftc.verification.studies.sweep_runs import METRICS, RUN_COLUMNS, SENSOR_COLUMNS

    keys = tuple(k for a in axes for k in a.keys)
    return ("point", *keys, *ROW_TAIL, *SENSOR_COLUMNS, *METRICS, *RUN_COLUMNS)


def summary_document(plan: dict[str, Any], points: list[PointSpec], rows: list[dict[str, object]], seconds: float, runs: int, samples: int) -> dict[str, Any]:
    groups = by_point(rows)
    return {
        "rftc": BANNER_MARK,
        "plan": plan,
        "runs": len(rows),
        "this_invocation": {"runs": runs, "samples": samples, "seconds": seconds, "samples_per_second": samples / seconds if seconds > 0 else None},
        "points": [{"point": p.index, "values": p.overrides, **point_stats(groups.get(p.index, []))} for p in points],
    }


def cmd_sweep(args: argparse.Namespace) -> int:
    from rftc.sweeps.engine import SweepProgress, Work, batch_size, dask_client, run_work
    from rftc.sweeps.figures import sweep_figures
    from rftc.sweeps.store import SUMMARY_FILE, RunStore, prepare_folder
    from rftc.verification.experiments import paper_experiment, sample_count

    check_budget(args)
    check_cluster_options(args)
    if not args.output:
        raise SpecError("--output", "must name a folder (it was empty)", "")
    text, base = read_spec_data(args.spec)
    axes = [parse_vary(v) for v in args.vary]
    keys = [k for a in axes for k in a.keys]
    if len(set(keys)) != len(keys):
        raise SpecError("--vary", "names a key twice", ",".join(keys))
    sets = [parse_set(s) for s in args.set]
    set_keys = [k for k, _ in sets]
    for key in set_keys:
        # the point's value would silently win over the fixed one (which was then never
        # even checked: --set rig.duration=abc beside --vary rig.duration=1 ran, exit 0)
        if set_keys.count(key) > 1:
            raise SpecError("--set", "names a key twice: give each key one value", key)
        if key in keys:
            raise SpecError("--set", "names a key --vary sweeps: give it one way (--vary KEY=VALUE for one value)", key)
    points = plan_points(base, axes, sets, args.samples, args.seed, args.realisations)
    for p in points:
        paper_experiment(p.spec, args.experiment)  # every point must have a rig the experiment runs on
    plan = {
        "spec_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "vary": list(args.vary),
        "set": list(args.set),
        "realisations": args.realisations,
        "samples": args.samples,
        "seed": args.seed,
        "experiment": args.experiment,
    }
    out = Path(args.output)
    prepare_folder(out, plan, args.resume, args.force)
    store = RunStore(out, columns(axes), args.resume, row_check(points, keys, args.realisations, args.seed))
    done = store.done()
    pending = {p.index: [k for k in range(args.realisations) if (p.index, k) not in done] for p in points}
    pending = {k: v for k, v in pending.items() if v}
    work = Work(points, pending, args.experiment, args.seed, args.traces)
    total = len(points) * args.realisations
    overrides = {p.index: p.overrides for p in points}
    progress = SweepProgress(total, total - work.runs)
    print(f"rftc sweep: {len(points)} points × {args.realisations} realisations = {total} runs; {work.runs} to do", file=sys.stderr)

    def on_rows(rows: list[dict[str, object]]) -> None:
        if args.traces:
            from rftc.reporting.traces import write_sweep_traces

            write_sweep_traces(out, rows)  # pops each row's series into DIR/traces/, before the row is stored
        store.append([{**{k: overrides[int(r["point"])].get(k, "") for k in keys}, **r} for r in rows])  # type: ignore[call-overload]
        progress.update(rows)

    samples = max(sample_count(paper_experiment(p.spec, args.experiment).duration, p.spec.ts) for p in points)
    try:
        if work.runs:
            with dask_client(args.scheduler, args.workers) as client:
                run_work(client, work, on_rows, args.batch or batch_size(samples, args.realisations))
    finally:
        store.close()
    summary = summary_document(plan, points, store.rows, progress.seconds, progress.runs, progress.samples)
    files: dict[str, str | bytes] = {SUMMARY_FILE: json.dumps(summary, indent=2, default=str) + "\n"}
    from rftc.reporting.traces import csv_as_parquet

    figures = sweep_figures(axes, store.rows, overrides)
    files.update(figures)
    files["runs.parquet"] = csv_as_parquet(out / "runs.csv")  # the table beside its CSV: pd.read_parquet(DIR / "runs.parquet")
    write_files(out, files, force=True)
    print(f"rftc sweep: {len(store.rows)} rows in {out / 'runs.csv'} and {out / 'runs.parquet'}; summary in {out / SUMMARY_FILE}; {len(figures)} figures")
    return EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run the rig over a grid or random samples of spec and rig parameters, with the generated C in the loop",
        description="Run the paper's experiment on the spec's rig for every design point (the grid of the --vary "
        "axes, times --samples random draws) and every realisation (encoder zero offset, noise seed), with the "
        "generated C in the loop, compiled once per point, on a Dask cluster (a LocalCluster on every core "
        "unless --scheduler). Writes DIR/runs.csv one row per run as it goes, then DIR/summary.json and DIR/figures/.",
    )
    p.add_argument("spec", metavar="SPEC", help="path of the TOML design spec (with a [rig] section)")
    p.add_argument(
        "--vary",
        metavar="KEY=VALUES",
        action="append",
        default=[],
        help="a swept axis: KEY a dotted spec path (observer.iota, rig.sensor.bits, observer.poles.bandwidth, "
        "sampling.period, ...), keys joined by + move together, or variant (design|baseline|linear_observer) or "
        "gain_factor; VALUES a list a,b,c, a grid lin:A:B:N or log:A:B:N, or a draw uniform:A:B, loguniform:A:B, int:A:B",
    )
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], help="a fixed override of every point")
    p.add_argument("--realisations", type=int, default=1, metavar="K", help="runs per design point (encoder offset and noise seed drawn per run)")
    p.add_argument("--samples", type=int, default=0, metavar="S", help="random draws of the uniform:/loguniform:/int: axes")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws and the realisations (default 0)")
    p.add_argument("--experiment", type=int, choices=(1, 2, 3), default=1, help="the paper's experiment (default 1, offload)")
    add_cluster_options(p)
    p.add_argument("--batch", type=int, metavar="B", help="realisations per task (default: about 4e5 samples a task)")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write (created if missing)")
    p.add_argument(
        "--traces",
        action="store_true",
        help="keep every run's time series (t, r, output, y, x, x-hat, u) in DIR/traces/point<P>_r<K>.parquet: pd.read_parquet(DIR / 'traces')",
    )
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR: skip every run runs.csv holds")
    p.add_argument("--force", action="store_true", help="start again in a DIR that holds a sweep or foreign files")
    p.set_defaults(func=cmd_sweep)
