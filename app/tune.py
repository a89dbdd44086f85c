"""``rftc tune``'s search: candidates scored by the median peak error over realisations of a sensor.

Every candidate is a set of overrides of the spec (``tune_space``) run with the generated
C in the loop on the sweep engine, under the same sensor and the same realisations
(common random numbers: realisation k has the same encoder offset and noise seed for
every candidate, so differences are the designs', not the draws').

1. Screening: the original, its linear baseline, the linear observer with the original
   law, and random draws, each over K₁ = ⌈K/2⌉ realisations.
2. Refinement: the rest of the budget steps from the best feasible candidate so far
   (the next ι either way, a bandwidth ×/÷ 1.2, the next ρ), K₁ realisations each.
3. Finalists (the best few feasible, the original and the baseline) are topped up to K
   realisations and run at the two ends of the gain-factor interval (f·M0 in the
   controller and observer, paper experiment 3's detuning), K₁ realisations each: a
   finalist must stay bounded there.
4. The recommendation is the finalist with the smallest median peak error among those
   that meet the constraints (median roughness ≤ R, every run bounded, bounded at both
   ends of the f-interval), the original and the baseline included; so it is never worse
   than the better of those two, and when one of them wins the result says so. Only when
   no finalist meets the constraints does the smallest peak error alone decide.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from rftc.designer.errors import SpecError
from rftc.sweep import Rows, Work
from rftc.sweep_plan import PointSpec, build_point
from rftc.sweep_stats import point_stats
from rftc.tune_space import iota_candidates, neighbours, random_candidate

FINALISTS = 3
REFINE_SHARE = 0.3  # of the budget spent stepping from the best so far
REFINE_BATCH = 4  # candidates per refinement round (a round is one engine call)


@dataclass
class Candidate:
    """One design tried: its overrides, where it came from, its rows and statistics."""

    index: int
    overrides: dict[str, object]
    origin: str  # original | baseline | linear observer | random | refinement
    point: PointSpec
    rows: list[dict[str, object]] = field(default_factory=list)
    gain_rows: list[dict[str, object]] = field(default_factory=list)
    finalist: bool = False

    @property
    def stats(self) -> dict[str, Any]:
        return point_stats(self.rows)

    def median(self, metric: str) -> float:
        value = self.stats[metric]["median"]
        return math.inf if value is None else float(value)

    @property
    def bounded_over_gain(self) -> bool | None:
        if not self.gain_rows:
            return None
        return all(bool(r["stable"]) for r in self.gain_rows)

    def feasible(self, max_roughness: float | None) -> bool:
        s = self.stats
        if not s["certified"] or s["stable_fraction"] < 1 or not math.isfinite(self.median("peak_error")):
            return False
        return max_roughness is None or self.median("roughness") <= max_roughness


@dataclass(frozen=True)
class TuneSettings:
    budget: int  # candidate designs, the original and the baseline included
    realisations: int  # K
    max_roughness: float | None
    gain_interval: tuple[Fraction, Fraction]
    seed: int
    experiment: int = 1


@dataclass
class TuneResult:
    candidates: list[Candidate]
    chosen: Candidate
    original: Candidate
    baseline: Candidate
    fell_back: bool  # no candidate beat the better of original and baseline
    settings: TuneSettings
    runs: int
    samples: int


Evaluate = Callable[[Work], Rows]


def _screen_realisations(k: int) -> int:
    return max(1, math.ceil(k / 2))


class Tuner:
    """Holds the candidates and runs them through ``evaluate`` (the sweep engine)."""

    def __init__(self, base: dict[str, Any], fixed: dict[str, object], settings: TuneSettings, evaluate: Evaluate) -> None:
        self.base, self.fixed, self.settings, self.evaluate = base, fixed, settings, evaluate
        self.candidates: list[Candidate] = []
        self.rng = np.random.default_rng(settings.seed)
        self.seen: set[str] = set()
        self.next_point = 0
        self.runs = self.samples = 0
        probe = build_point(0, base, fixed).spec
        self.big_n = probe.N

    def _point(self, overrides: dict[str, object]) -> PointSpec:
        point = build_point(self.next_point, self.base, {**self.fixed, **overrides})
        self.next_point += 1
        return point

    def add(self, overrides: dict[str, object], origin: str) -> Candidate | None:
        """A new candidate, or None for a repeat or a spec the parser rejects (a ρ, ι out of range)."""
        key = repr(sorted(overrides.items()))
        if key in self.seen:
            return None
        self.seen.add(key)
        try:
            point = self._point(overrides)
        except SpecError:
            return None
        cand = Candidate(len(self.candidates), dict(overrides), origin, point)
        self.candidates.append(cand)
        return cand

    def _run(self, jobs: list[tuple[Candidate, PointSpec, list[int], bool]]) -> None:
        """Run (candidate, point, realisations, is_gain_check) jobs in one engine call."""
        points = [p for _, p, _, _ in jobs]
        by_point = {p.index: (c, gain) for c, p, _, gain in jobs}
        rows = self.evaluate(Work(points, {p.index: ks for _, p, ks, _ in jobs if ks}, self.settings.experiment, self.settings.seed))
        for row in rows:
            cand, gain = by_point[int(row["point"])]  # type: ignore[call-overload]
            (cand.gain_rows if gain else cand.rows).append(row)
            self.runs += 1
            self.samples += int(row["samples"])  # type: ignore[call-overload]
        for cand, _, _, _ in jobs:
            cand.rows.sort(key=lambda r: int(r["realisation"]))  # type: ignore[call-overload]

    def _screen(self, cands: list[Candidate]) -> None:
        k1 = _screen_realisations(self.settings.realisations)
        self._run([(c, c.point, list(range(k1)), False) for c in cands])

    def best(self, pool: list[Candidate] | None = None) -> Candidate | None:
        feasible = [c for c in (pool or self.candidates) if c.feasible(self.settings.max_roughness)]
        return min(feasible, key=lambda c: (c.median("peak_error"), c.index)) if feasible else None

    def run(self) -> TuneResult:
        s = self.settings
        if s.budget < 3:
            raise SpecError("--budget", "must be >= 3 (the original, its baseline and one candidate)", s.budget)
        original = self.add({}, "original")
        baseline = self.add({"observer.iota": 0, "controller.rho": 1}, "baseline")
        assert original is not None and baseline is not None
        self.add({"observer.iota": 0}, "linear observer")
        screening = max(len(self.candidates), s.budget - int(REFINE_SHARE * s.budget))
        tries = 0
        while len(self.candidates) < screening and tries < 50 * s.budget:
            tries += 1
            self.add(random_candidate(self.base, self.big_n, self.rng), "random")
        self._screen(list(self.candidates))
        tries = 0
        while len(self.candidates) < s.budget and tries < 50 * s.budget:
            start = self.best() or original
            fresh = []
            while len(fresh) < min(REFINE_BATCH, s.budget - len(self.candidates)) and tries < 50 * s.budget:
                tries += 1
                cand = self.add(neighbours(self.base, start.overrides, self.big_n, self.rng), "refinement")
                if cand is not None:
                    fresh.append(cand)
            if not fresh:
                break
            self._screen(fresh)
        return self._finish(original, baseline)

    def _finish(self, original: Candidate, baseline: Candidate) -> TuneResult:
        s = self.settings
        k1 = _screen_realisations(s.realisations)
        ranked = sorted((c for c in self.candidates if c.feasible(s.max_roughness) and c not in (original, baseline)), key=lambda c: c.median("peak_error"))
        finalists = [*ranked[:FINALISTS], original, baseline]
        jobs: list[tuple[Candidate, PointSpec, list[int], bool]] = []
        for cand in finalists:
            cand.finalist = True
            jobs.append((cand, cand.point, list(range(k1, s.realisations)), False))
            for f in s.gain_interval:
                gain_point = self._point({**cand.overrides, "gain_factor": str(f)})
                jobs.append((cand, gain_point, list(range(k1)), True))
        self._run(jobs)
        pool = [original, baseline, *ranked[:FINALISTS]]  # on a tie the original or the baseline stays

        def order(c: Candidate) -> tuple[bool, float]:
            return (not (c.feasible(s.max_roughness) and c.bounded_over_gain), c.median("peak_error"))

        chosen = min(pool, key=order)
        return TuneResult(list(self.candidates), chosen, original, baseline, chosen in (original, baseline), s, self.runs, self.samples)


def searched_space(big_n: int) -> list[str]:
    """Words for what the tuner searched, for the tuned spec's header and the report."""
    from rftc.tune_space import CONTROLLER_FACTORS, OBSERVER_FACTORS, RHOS

    iotas = iota_candidates(big_n)
    return [
        f"observer.iota: 0 (linear observer) and -2/q for odd q in {2 * big_n + 1}..{iotas[-1].denominator} ({len(iotas)} values in (-1/{big_n}, 0])",
        f"observer bandwidth: the spec's times a factor in [{OBSERVER_FACTORS[0]}, {OBSERVER_FACTORS[1]}] (log-uniform, then steps of 1.2)",
        f"controller bandwidth: the spec's times a factor in [{CONTROLLER_FACTORS[0]}, {CONTROLLER_FACTORS[1]}]",
        "controller.rho: " + ", ".join(str(r) for r in RHOS),
    ]
