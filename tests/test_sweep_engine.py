"""The sweep engine on a real Dask cluster: the same rows as a serial loop, a worker killed
mid-sweep costs nothing, and a sweep killed and resumed writes the table an uninterrupted
run writes. Horizons are short (2.2 s, the band window [2, 2.2] s) and runs few."""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hang_guard import HANG_S

from rftc.sweeps.engine import Work, run_work
from rftc.sweeps.plan import build_point, parse_vary, point_overrides
from rftc.sweeps.stats import by_point, point_stats
from rftc.verification.studies.sweep_runs import Point, evaluate

ROOT = Path(__file__).resolve().parents[1]
SEED = 3
#: A coarse encoder makes the two points' loops differ in every metric.
OVERRIDES = {"rig.duration": "2.2", "rig.sensor.kind": "encoder", "rig.sensor.bits": 12}


def short_spec(tmp_path: Path) -> Path:
    text = (ROOT / "examples" / "paper-manipulator.toml").read_text()
    text = text.replace("duration = 6 ", 'duration = "2.2" ').replace('sensor = { kind = "ideal" }', 'sensor = { kind = "encoder", bits = 12 }')
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def points():
    base = tomllib.loads((ROOT / "examples" / "paper-manipulator.toml").read_text())
    axes = [parse_vary("variant=design,baseline")]
    return [build_point(i, base, {**OVERRIDES, **o}) for i, o in enumerate(point_overrides(axes, 0, 0))]


def _strip(rows):
    return sorted(({k: v for k, v in r.items() if k != "seconds"} for r in rows), key=lambda r: (r["point"], r["realisation"]))


def serial_rows(pts, realisations):
    return _strip({"point": p.index, **evaluate(Point(p.spec), k, SEED)} for p in pts for k in range(realisations))


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR) as lc, Client(lc) as client:
        yield client


@pytest.mark.slow
def test_sweep_rows_and_statistics_equal_a_serial_loop_and_a_killed_worker_costs_nothing(cluster):
    pts, realisations = points(), 4
    work = Work(pts, {p.index: list(range(realisations)) for p in pts}, experiment=1, seed=SEED)
    got, killed = [], []

    def on_rows(rows):
        got.extend(rows)
        if not killed:  # kill a worker that is running a task right now
            busy = [w for w, keys in cluster.processing().items() if any(str(k).startswith("run_batch") for k in keys)]
            if busy:
                pid = cluster.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    run_work(cluster, work, on_rows, batch=1)
    assert killed, "no worker was busy when the first rows came back: the kill did not happen"
    keys = [(r["point"], r["realisation"]) for r in got]
    assert len(keys) == len(set(keys)) == len(pts) * realisations  # none lost, none twice
    serial = serial_rows(pts, realisations)
    assert _strip(got) == serial
    # statistics, computed independently of the engine's own summary code, agree too
    for index, rows in by_point(got).items():
        mine = [r["peak_error"] for r in serial if r["point"] == index]
        assert point_stats(rows)["peak_error"]["median"] == float(np.median(mine))
    design, baseline = (point_stats(r)["peak_error"]["median"] for r in by_point(got).values())
    assert design > 2 * baseline  # the fact at 2^12: the design is worse than its baseline


def _table(path: Path):
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    return sorted(({k: v for k, v in r.items() if k != "seconds"} for r in rows), key=lambda r: (int(r["point"]), int(r["realisation"])))


def _sweep(spec: Path, out: Path, *extra: str) -> list[str]:
    args = ["sweep", str(spec), "--vary", "variant=design,baseline", "--realisations", "3", "--seed", str(SEED)]
    return [str(Path(sys.executable).with_name("rftc")), *args, "--workers", "1", "--batch", "1", "-o", str(out), *extra]


@pytest.mark.slow
def test_a_sweep_killed_and_resumed_writes_the_uninterrupted_table(tmp_path):
    spec = short_spec(tmp_path)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    subprocess.run(_sweep(spec, whole), check=True, capture_output=True, timeout=HANG_S)
    proc = subprocess.Popen(_sweep(spec, cut), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    runs = cut / "runs.csv"
    deadline = time.monotonic() + HANG_S  # a hang guard: a loaded machine may take minutes for two rows
    while time.monotonic() < deadline and proc.poll() is None:
        if runs.is_file() and runs.read_text().count("\n") >= 3:  # header and two rows
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # the command and its cluster, without warning
    proc.wait()
    before = runs.read_text().count("\n") - 1
    assert 2 <= before < 6
    with runs.open("a") as handle:
        handle.write("1,baseline,2,99")  # a row cut short by the kill: no newline
    done = subprocess.run([*_sweep(spec, cut), "--resume"], capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    assert f"{6 - before} to do" in done.stderr  # finished rows were not computed again
    assert _table(runs) == _table(whole / "runs.csv")


@pytest.mark.slow
def test_the_cli_runs_on_an_existing_scheduler_and_writes_the_summary(cluster, tmp_path):
    from rftc.cli import main

    spec, out = short_spec(tmp_path), tmp_path / "on-scheduler"
    args = ["sweep", str(spec), "--vary", "variant=design,baseline", "--realisations", "2", "--seed", str(SEED), "--scheduler", cluster.scheduler.address]
    assert main([*args, "-o", str(out)]) == 0
    serial = serial_rows(points(), 2)
    table = _table(out / "runs.csv")
    assert [r.pop("variant") for r in table] == ["design", "design", "baseline", "baseline"]
    assert table == [{k: _text(v) for k, v in r.items()} for r in serial]
    summary = json.loads((out / "summary.json").read_text())
    for p in summary["points"]:  # the summary's median is the median of the point's rows
        mine = [r["peak_error"] for r in serial if r["point"] == p["point"]]
        assert p["peak_error"]["median"] == float(np.median(mine)) and p["runs"] == 2
    assert (out / "figures" / "sweep_variant.png").is_file()


def _text(value):
    from rftc.sweeps.store import format_value

    return format_value(value)
