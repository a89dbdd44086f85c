"""Where finite time wins: both families tuned per regime, and the ratio at equal (capped) roughness.

Run: python bench/regimes.py [--regimes 18,20,23,ideal,load,m0.5,m2,slow] [--budget 20]
                             [--realisations 3] [--fresh-realisations 8] [--workers 2] [--smoke]

Issue 24, item 5. Per regime (the bundled spec with one thing changed), one tune of both
families (``rftc.tuning.search.Tuner``, what ``rftc tune`` runs: the same bounds, budget, warm start and
fresh re-runs; the budget is per family), roughness cap 0.35. The regimes:

- ``18``, ``20``, ``23``: a 2^b-count encoder (fine encoders, typical of servo drives);
- ``ideal``: the ideal sensor (no quantisation, no noise: one realisation says everything);
- ``load``: experiment 2 (the load step, 30·M0 N m on t ∈ [3, 4.5) s) at 2^16 counts;
- ``m0.5``, ``m2``: model error, the true inertia M = 0.5·M0 or 2·M0 (the spec's 0.8) at 2^16;
- ``slow``: sampling ten times slower, Ts = 1e-3 s, with the implicit step (backward Euler),
  at 2^16 (the bounds follow Ts: ω_o ≤ 0.3/Ts).

Per regime it prints both chosen designs' fresh medians [quartiles] of peak |e| (experiment's
window) and roughness, and the verdict's ratio: realisation by realisation (common random
numbers, so the two designs see the same offsets and noise), peak(linear)/peak(finite-time),
its median and quartiles; > 1 means finite time is smaller. "= linear" means the finite-time
search found nothing better than the linear design it contains (the ratio is 1 exactly).
Then the wall and CPU seconds of the regime (this process and its Dask workers and
compilers) and the load average. Not a test: the numbers depend on the budget, the seed and
the machine; ``--smoke`` (one regime, a 2.5 s run, tiny budget) checks the table's shape.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import sys
import tempfile
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from rftc.commands.sweep import read_spec_data
from rftc.sweeps.engine import batch_size, dask_client, run_work
from rftc.sweeps.plan import build_point
from rftc.tuning.search import Design, Tuner, TuneSettings
from rftc.verification.experiments import paper_experiment, sample_count

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "paper-manipulator.toml"
CAP = 0.35


@dataclass(frozen=True)
class Regime:
    key: str
    words: str
    bits: int | None  # None: the ideal sensor
    fixed: tuple[tuple[str, object], ...] = ()  # spec overrides besides the sensor
    experiment: int = 1


REGIMES = {
    r.key: r
    for r in (
        Regime("18", "2^18 counts", 18),
        Regime("20", "2^20 counts", 20),
        Regime("23", "2^23 counts", 23),
        Regime("ideal", "ideal sensor", None),
        Regime("load", "load step (exp. 2), 2^16", 16, (), 2),
        Regime("m0.5", "M/M0 = 0.5, 2^16", 16, (("rig.inertia_ratio", "0.5"),)),
        Regime("m2", "M/M0 = 2, 2^16", 16, (("rig.inertia_ratio", "2"),)),
        Regime("slow", "Ts = 1e-3 implicit, 2^16", 16, (("sampling.period", "1e-3"), ("codegen.scheme", "implicit"))),
    )
}


def cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def worker_cpu(client: Any) -> float:
    """CPU seconds of the Dask workers so far (they are not this process's waited-for children)."""

    def cpu() -> float:
        own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime

    return float(sum(client.run(cpu).values()))


def tune_regime(client: Any, base: dict[str, Any], regime: Regime, a: argparse.Namespace, db: Path) -> Any:
    sensor: dict[str, object] = {"kind": "ideal"} if regime.bits is None else {"kind": "encoder", "bits": regime.bits}
    fixed: dict[str, object] = {"rig.sensor": sensor, **dict(regime.fixed)}
    probe = build_point(0, base, fixed).spec
    samples = sample_count(paper_experiment(probe, regime.experiment).duration, probe.ts)

    def evaluate(work: Any) -> list[dict[str, object]]:
        rows: list[dict[str, object]] = []
        run_work(client, work, rows.extend, batch_size(samples, max(len(v) for v in work.pending.values())))
        return rows

    k = 1 if regime.bits is None else a.realisations  # the ideal sensor draws nothing: one run says everything
    k_fresh = 1 if regime.bits is None else a.fresh_realisations
    settings = TuneSettings(a.budget, k, k_fresh, CAP, (Fraction(85, 100), Fraction(6, 5)), a.seed, max(2, 2 * a.workers), regime.experiment)
    plan = {"regime": regime.key, "budget": a.budget, "seed": a.seed}
    return Tuner(base, fixed, settings, evaluate, f"sqlite:///{db}", plan, False).run()


def cell(d: Design, metric: str) -> str:
    s = d.stats(True)[metric]
    if s["median"] is None:
        return "–"
    if s["q1"] == s["q3"]:
        return f"{s['median']:.3g}"
    return f"{s['median']:.3g} [{s['q1']:.3g}, {s['q3']:.3g}]"


def design_words(d: Design) -> str:
    o = d.overrides
    return (
        f"m={o['disturbance.order']} wo={o['observer.poles']['bandwidth']} wc={o['controller.poles']['bandwidth']} "
        f"iota={o['observer.iota']} rho={o['controller.rho']}"
    )


def row_text(cells: tuple[str, ...], widths: tuple[int, ...]) -> str:
    return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regimes", default=",".join(REGIMES), help=f"comma-separated, of {', '.join(REGIMES)}")
    ap.add_argument("--budget", type=int, default=20, help="trials per family (rftc tune's default is 40)")
    ap.add_argument("--realisations", type=int, default=3, help="per trial")
    ap.add_argument("--fresh-realisations", type=int, default=8, help="per fresh re-run (what the table reports)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="one regime on a 2.5 s run, budget 4, K = 1: the table's shape only")
    a = ap.parse_args()
    unknown = [r for r in a.regimes.split(",") if r not in REGIMES]
    if unknown:
        ap.error(f"--regimes: unknown {', '.join(unknown)} (one of {', '.join(REGIMES)})")
    text, base = read_spec_data(str(SPEC))
    if a.smoke:
        base["rig"]["duration"] = "2.5"
        a.regimes, a.budget, a.realisations, a.fresh_realisations = "m2", 4, 1, 2
    print(f"# machine : {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}")
    print(
        f"# spec    : {SPEC.name}, roughness cap {CAP}, budget {a.budget} trials per family, K = {a.realisations} per trial, "
        f"K' = {a.fresh_realisations} fresh, seed {a.seed}, {a.workers} workers"
    )
    widths = (28, 30, 7, 30, 7, 26, 7, 7, 0)  # cells are joined by two spaces: a cell never runs into the next
    header = row_text(
        ("regime", "finite-time peak [deg]", "rough", "linear peak [deg]", "rough", "lin/FT (paired) [q1, q3]", "wall s", "CPU s", "load"), widths
    )
    rows: list[str] = []
    with tempfile.TemporaryDirectory(prefix="rftc-bench-regimes-") as tmp, dask_client(None, a.workers) as client:
        for key in a.regimes.split(","):
            regime = REGIMES[key]
            load0 = os.getloadavg()[0]
            wall, cpu, wcpu = time.perf_counter(), cpu_seconds(), worker_cpu(client)
            result = tune_regime(client, base, regime, a, Path(tmp) / f"{key}.db")
            wall, cpu = time.perf_counter() - wall, cpu_seconds() - cpu + worker_cpu(client) - wcpu
            ft, lin, v = result.chosen["finite-time"], result.chosen["linear"], result.verdict
            if ft.overrides == lin.overrides:
                ratio = "= linear (1)"
            elif math.isnan(v.ratio):
                ratio = f"{v.winner} (other infeasible)"
            elif v.q1 == v.q3:
                ratio = f"{v.ratio:.3g} (no spread)"
            else:
                ratio = f"{v.ratio:.3g} [{v.q1:.3g}, {v.q3:.3g}]"
            line = row_text(
                (
                    regime.words,
                    cell(ft, "peak_error"),
                    f"{ft.median('roughness', True):.3g}",
                    cell(lin, "peak_error"),
                    f"{lin.median('roughness', True):.3g}",
                    ratio,
                    f"{wall:.0f}",
                    f"{cpu:.0f}",
                    f"{load0:.1f}->{os.getloadavg()[0]:.1f}",
                ),
                widths,
            )
            rows.append(line)
            print(f"\n## {regime.words}: verdict {v.winner}; K' = {result.settings.fresh_realisations} fresh realisations, {result.runs} runs")
            print(f"  finite-time: {design_words(ft)}")
            print(f"  linear     : {design_words(lin)}")
            print(f"  {line}")
            sys.stdout.flush()
    print("\n## where finite time wins (fresh medians [quartiles]; ratio > 1: finite time smaller)")
    print(header)
    for line in rows:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
