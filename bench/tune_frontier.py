"""Both families' fronts per resolution with ``rftc tune``, and the goals of issue 24.

Run: python bench/tune_frontier.py [--bits 12,14,16,20,ideal] [--grid-bits 14,16] [--grid 10]
                                   [--budget 40] [--workers 2] [--keep DIR] [--smoke]

1. Per resolution (2^b counts, or the ideal sensor): one ``rftc tune`` of the bundled spec at
   the default budget (or --budget), roughness cap 0.35. Prints each family's front re-run on
   fresh realisations (median [q1, q3] of peak |e| and roughness, max |u|), the verdict, and
   the tune's wall and CPU seconds (this process and its children: the Dask workers and the
   compilers) with the load average before and after.
2. Per --grid-bits resolution: a dense ω_o × ω_c grid of the linear GPIO + GPI law (m = 3,
   ζ = 1, κ_o = ω_o, the paper's shape, log-spaced over --box, default ω_o ∈ [100, 1500], ω_c ∈ [30, 600]) with ``rftc sweep`` on the
   SAME fresh realisations as the tune's re-runs (its --seed is the tune's fresh seed); the
   best grid point at roughness ≤ 0.35 against the tuned linear design.
Ends with the goals: the tuned linear design within 10 % of the grid's best at 2^14 and 2^16;
the finite-time family's best never worse than the linear family's (fresh medians, at the
cap) at every resolution run; both fronts of one resolution in <= 90 s wall. Not a test: the
numbers depend on the machine and on what else it runs (the load average is printed).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

from rftc.cli import main as rftc_main
from rftc.tuning.search import fresh_seed

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "paper-manipulator.toml"
CAP = 0.35
OWN: dict[str, float] = {}  # tune folder -> this process's CPU seconds in it
GRID_BEST: dict[int, dict[str, object]] = {}  # bits -> the grid's best point's overrides
SECOND_SEED, SECOND_K = 12345, 16  # the second look: realisations neither the grid nor the tune chose on


def cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def own_cpu_seconds() -> float:
    """This process alone (the Optuna studies, the points' specs, the statistics): the serial part."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime


def quiet(args: list[str]) -> int:
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        return rftc_main(args)


def _cell(stats: dict | None, metric: str) -> str:
    if not stats or stats[metric]["median"] is None:
        return "–"
    s = stats[metric]
    return f"{s['median']:.3g} [{s['q1']:.3g}, {s['q3']:.3g}]"


def tune(spec: Path, sensor: str, out: Path, budget: int | None, workers: int, realisations: int | None) -> tuple[dict, float, float, tuple[float, float]]:
    args = ["tune", str(spec), "--sensor", sensor, "--max-roughness", str(CAP), "--workers", str(workers), "-o", str(out), "--force"]
    if budget:
        args += ["--budget", str(budget)]
    if realisations:
        args += ["--realisations", str(realisations), "--fresh-realisations", str(2 * realisations)]
    load0 = os.getloadavg()[0]
    wall, cpu, own = time.perf_counter(), cpu_seconds(), own_cpu_seconds()
    code = quiet(args)
    wall, cpu, own = time.perf_counter() - wall, cpu_seconds() - cpu, own_cpu_seconds() - own
    OWN[str(out)] = own
    if code != 0:
        raise SystemExit(f"rftc tune {sensor} exited {code}")
    return json.loads((out / "tune.json").read_text()), wall, cpu, (load0, os.getloadavg()[0])


def _words(o: dict) -> str:
    return (
        f"m={o['disturbance.order']} wo={o['observer.poles']['bandwidth']} zo={o['observer.poles']['damping']} "
        f"wc={o['controller.poles']['bandwidth']} zc={o['controller.poles']['damping']} iota={o['observer.iota']} rho={o['controller.rho']}"
    )


def print_fronts(label: str, doc: dict) -> None:
    print(f"\n### {label}: fronts (fresh runs, {doc['settings']['fresh_realisations']} realisations; * chosen at roughness <= {CAP})")
    print(f"{'family':12} {'':1} {'peak |e| [deg]':28} {'roughness':26} {'max|u|':>9}  design")
    for fam in ("finite-time", "linear"):
        chosen = doc["chosen"][fam]["overrides"]
        for d in doc["fronts"][fam]:
            mark = "*" if d["overrides"] == chosen and d["trial"] == doc["chosen"][fam]["trial"] else ""
            u = d["fresh"]["max_abs_u"]["median"] if d["fresh"] else None
            words = _words(d["overrides"])
            print(f"{fam:12} {mark:1} {_cell(d['fresh'], 'peak_error'):28} {_cell(d['fresh'], 'roughness'):26} {u if u is None else f'{u:.3g}':>9}  {words}")
    for name, key in (("spec as given", "given"), ("paper baseline", "paper_baseline")):
        d = doc[key]
        print(f"{name:14} {_cell(d['fresh'], 'peak_error'):28} {_cell(d['fresh'], 'roughness'):26}")
    v = doc["verdict"]
    print(f"verdict: winner {v['winner']}, recommended {v['recommended']}, linear/finite-time {v['ratio_linear_over_ft']:.3g} [{v['q1']:.3g}, {v['q3']:.3g}]")
    for w in doc["edge_warnings"]:
        print(f"edge: {w}")


def grid_best(
    spec: Path, bits: int, n: int, seed: int, realisations: int, workers: int, box: tuple[float, float, float, float], keep: Path | None
) -> tuple[float | None, float | None, int, float, str]:
    """(best median peak at roughness <= CAP, its roughness, grid points, wall s, its ω_o and ω_c) of the
    linear ω_o × ω_c grid over ``box``; kept in ``keep`` (the grid does not depend on rftc tune's code)."""
    cached = keep / f"grid-{bits}-{n}-{':'.join(f'{x:g}' for x in box)}-{seed}-{realisations}.json" if keep else None
    if cached and cached.is_file():
        summary, wall = json.loads(cached.read_text()), 0.0
    else:
        summary, wall = _grid_sweep(spec, bits, n, seed, realisations, workers, box)
        if cached:
            cached.parent.mkdir(parents=True, exist_ok=True)
            cached.write_text(json.dumps(summary))
    ok = [
        p
        for p in summary["points"]
        if p["certified"] and p["stable_fraction"] == 1 and p["roughness"]["median"] is not None and p["roughness"]["median"] <= CAP
    ]
    if not ok:
        return None, None, len(summary["points"]), wall, "–"
    best = min(ok, key=lambda p: p["peak_error"]["median"])
    GRID_BEST[bits] = best["values"]
    where = ", ".join(f"{k.split('.')[0]} {v}" for k, v in best.get("values", best).items() if "bandwidth" in k)
    return best["peak_error"]["median"], best["roughness"]["median"], len(summary["points"]), wall, where


def second_look(spec: Path, sets: dict[str, object], workers: int) -> dict:
    """Median [q1, q3] of peak |e| and roughness of one design on SECOND_K realisations of SECOND_SEED,
    a stream neither the grid nor the tune chose on."""
    with tempfile.TemporaryDirectory(prefix="rftc-bench-second-") as tmp:
        args = ["sweep", str(spec), *(x for k, v in sets.items() for x in ("--set", f"{k}={v}"))]
        args += ["--realisations", str(SECOND_K), "--seed", str(SECOND_SEED), "--workers", str(workers), "-o", tmp]
        if quiet(args) != 0:
            raise SystemExit(f"rftc sweep (second look of {spec.name}) exited {quiet(args)}")
        return json.loads((Path(tmp) / "summary.json").read_text())["points"][0]


def _grid_sweep(spec: Path, bits: int, n: int, seed: int, realisations: int, workers: int, box: tuple[float, float, float, float]) -> tuple[dict, float]:
    b = SimpleNamespace(observer=box[:2], controller=box[2:])
    with tempfile.TemporaryDirectory(prefix="rftc-bench-grid-") as tmp:
        args = [
            "sweep",
            str(spec),
            "--set",
            "rig.sensor.kind=encoder",
            "--set",
            f"rig.sensor.bits={bits}",
            "--set",
            "observer.iota=0",
            "--set",
            "controller.rho=1",
        ]
        args += ["--set", "observer.poles.damping=1", "--set", "controller.poles.damping=1"]
        args += ["--vary", f"observer.poles.bandwidth+observer.poles.kappa=log:{b.observer[0]:.6g}:{b.observer[1]:.6g}:{n}"]
        args += ["--vary", f"controller.poles.bandwidth=log:{b.controller[0]:.6g}:{b.controller[1]:.6g}:{n}"]
        args += ["--realisations", str(realisations), "--seed", str(seed), "--workers", str(workers), "-o", tmp]
        wall = time.perf_counter()
        code = quiet(args)
        wall = time.perf_counter() - wall
        if code != 0:
            raise SystemExit(f"rftc sweep (grid at 2^{bits}) exited {code}")
        return json.loads((Path(tmp) / "summary.json").read_text()), wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bits", default="12,14,16,20,ideal")
    ap.add_argument("--grid-bits", default="14,16")
    ap.add_argument("--grid", type=int, default=8, help="points per axis of the ω_o × ω_c grid")
    ap.add_argument("--box", default="100:1500:30:600", help="the grid's ω_o and ω_c ranges, WO_LO:WO_HI:WC_LO:WC_HI (rad/s, log-spaced)")
    ap.add_argument("--budget", type=int, help="trials per family (default: rftc tune's)")
    ap.add_argument("--realisations", type=int, help="per trial (default: rftc tune's); the fresh re-runs take twice as many")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", metavar="DIR", help="keep each tune's folder in DIR/<bits>")
    ap.add_argument("--grid-only", action="store_true", help="run the grids alone, against the tunes kept in --keep DIR")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes on a 2.5 s run (CI): the table's shape only")
    a = ap.parse_args()
    spec = SPEC
    holder = tempfile.TemporaryDirectory(prefix="rftc-bench-tune-")
    root = Path(a.keep) if a.keep else Path(holder.name)
    if a.smoke:
        short = Path(holder.name) / "short.toml"
        short.write_text(SPEC.read_text().replace("duration = 6 ", 'duration = "2.5" '))
        spec, a.bits, a.grid_bits, a.grid, a.budget, a.realisations = short, "12", "12", 2, 4, 1
    print(f"# machine : {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}")
    print(f"# spec    : {spec.name}, experiment 1, roughness cap {CAP}, {a.workers} workers")
    results: dict[str, tuple[dict, float, float, tuple[float, float]]] = {}
    if a.grid_only:  # the grids alone, against the tunes kept in --keep DIR/<bits>/tune.json
        a.bits = ""
        for b in a.grid_bits.split(","):
            results[b] = (json.loads((root / b / "tune.json").read_text()), 0.0, 0.0, (0.0, 0.0))
    for b in filter(None, a.bits.split(",")):
        sensor = "ideal" if b == "ideal" else f"encoder:{b}"
        out = root / b
        results[b] = tune(spec, sensor, out, a.budget, a.workers, a.realisations)
        doc, wall, cpu, (l0, l1) = results[b]
        print_fronts("ideal sensor" if b == "ideal" else f"2^{b} counts", doc)
        own = OWN[str(out)]
        print(
            f"tune: {wall:.1f} s wall, {cpu:.1f} s CPU (this process and its children; {own:.1f} s this process), {doc['runs']} runs; "
            f"load average {l0:.1f} -> {l1:.1f}; on 2 idle cores about {own + (cpu - own) / 2:.0f} s (this process's CPU + the workers' / 2)"
        )
        sys.stdout.flush()
    print("\n## summary at roughness <= 0.35 (fresh medians [quartiles])")
    print(f"{'sensor':8} {'finite-time peak':26} {'rough':7} {'linear peak':26} {'rough':7} {'paper GPIC peak':16} {'verdict':12} {'wall s':>7}")
    for b, (doc, wall, _cpu, _l) in results.items():
        ft, lin, base = doc["chosen"]["finite-time"]["fresh"], doc["chosen"]["linear"]["fresh"], doc["paper_baseline"]["fresh"]
        print(
            f"{b:8} {_cell(ft, 'peak_error'):26} {ft['roughness']['median']:<7.3g} {_cell(lin, 'peak_error'):26} {lin['roughness']['median']:<7.3g} "
            f"{(base['peak_error']['median'] or float('nan')):<16.3g} {doc['verdict']['recommended']:12} {wall:7.1f}"
        )
    goals = []
    for b in a.grid_bits.split(","):
        if b not in results:
            continue
        doc = results[b][0]
        k = doc["settings"]["fresh_realisations"]
        box = tuple(float(x) for x in a.box.split(":"))
        best, rough, points, wall, where = grid_best(
            spec, int(b), a.grid, fresh_seed(doc["settings"]["seed"]), k, a.workers, box, Path(a.keep) if a.keep else None
        )  # type: ignore[arg-type]
        tuned = doc["chosen"]["linear"]["fresh"]["peak_error"]["median"]
        print(
            f"\n### grid at 2^{b}: {points} linear GPIO points (m = 3, ζ = 1, κ_o = ω_o; ω_o × ω_c over {a.box}), {k} realisations (the tune's fresh ones), {wall:.0f} s wall"
        )
        print(
            f"grid best at roughness <= {CAP}: {best if best is None else f'{best:.3g}'} deg (roughness {rough if rough is None else f'{rough:.3g}'}; {where}); "
            f"tuned linear {tuned:.3g} deg ({_words(doc['chosen']['linear']['overrides'])})"
        )
        if best is not None:
            goals.append((tuned <= 1.1 * best, f"tuned linear at 2^{b} within 10 % of the grid's best: {tuned:.3g} vs {best:.3g} deg ({tuned / best:.2f}x)"))
            # the grid chose its best on the very realisations it is scored on; both again on a third stream
            grid_sets = {"rig.sensor.kind": "encoder", "rig.sensor.bits": b, "observer.poles.damping": 1, "controller.poles.damping": 1}
            grid_again = second_look(spec, {**grid_sets, **GRID_BEST[int(b)]}, a.workers)
            tuned_again = second_look(root / b / "tuned-linear.toml", {}, a.workers)
            g, t = grid_again["peak_error"]["median"], tuned_again["peak_error"]["median"]
            print(
                f"second look ({SECOND_K} realisations of seed {SECOND_SEED}, chosen on by neither): grid's best {_cell(grid_again, 'peak_error')} deg "
                f"(roughness {grid_again['roughness']['median']:.3g}), tuned linear {_cell(tuned_again, 'peak_error')} deg "
                f"(roughness {tuned_again['roughness']['median']:.3g}): {t / g:.2f}x"
            )
            goals.append(
                (
                    t <= 1.1 * g,
                    f"second look at 2^{b}: tuned linear within 10 % of the grid's best, both on fresh realisations: {t:.3g} vs {g:.3g} deg ({t / g:.2f}x)",
                )
            )
    for b, (doc, _w, _c, _l) in results.items():
        ft, lin = (doc["chosen"][f]["fresh"]["peak_error"]["median"] for f in ("finite-time", "linear"))
        goals.append((ft <= lin * 1.0000001, f"finite-time best never worse than linear best at {b}: {ft:.3g} vs {lin:.3g} deg"))
    walls = [w for _d, w, _c, _l in results.values() if w]
    if walls:
        goals.append((max(walls) <= 90, f"both fronts of one resolution in <= 90 s wall: longest {max(walls):.0f} s (load average is above)"))
    print("\n## goals")
    for met, text in goals:
        print(f"[{'met' if met else 'NOT met'}] {text}")
    holder.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
