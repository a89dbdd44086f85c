"""``rftc tune``'s search: both families on Optuna, their fronts, and fresh re-runs of the fronts.

1. Search. Each family (``tune_families``: finite-time and linear, the same parameters,
   bounds and budget) is one Optuna study, a multi-objective TPE (median peak error and
   median roughness over K realisations, both minimised; a run that diverges, a design
   that is not certified or a roughness above 1.5 times the cap is infeasible), stored in
   ``tune.db`` (SQLite, Optuna's RDB storage) so ``--resume`` continues where a killed tune
   stopped. Trials are asked in batches and run on the sweep engine (``rftc.sweeps.engine``)
   under common random numbers: realisation k has the same encoder offset and noise seed
   in every trial. Both studies start from the same warm start (``tune_families.warm_start``:
   the paper's polynomial shape on a 3 × 3 bandwidth grid, at a budget of 20 or more). The
   linear family runs first; its best points are enqueued into the finite-time study (which
   contains the linear family), inside the same budget.
2. Refinement. From a budget of 20 on, TPE has 60 % of each family's budget and a local
   refinement the rest (:meth:`Tuner.refine`): the best trade-offs scaled to the cap
   (:func:`to_cap`), then 3 × 3 grids in ω_o × ω_c around the best design so far at the cap
   (:func:`score`), finer at each stage; an Optuna study of its own.
3. Fronts. Per family, the trials no feasible trial of that family beats in both median
   peak error and median roughness.
4. Choice (:meth:`Tuner.validate`). Per family, its ``VALIDATE`` best trials at the cap run
   on 2K more realisations of the search's stream; the choice is the one with the least
   median peak error at median roughness ≤ R over its 3K runs (the least rough when none
   is). The finite-time family's candidates include the linear choice.
5. Fresh re-runs. Every front point (at most ``FRONT_MAX`` per family), the spec as given
   and its paper-gains linear baseline are run again on K' fresh realisations (another
   base seed: new offsets and noise seeds), and the two chosen designs at both ends of the
   gain-factor interval; every number reported comes from these runs, so the search's
   selection of lucky draws does not reach the report. The verdict (:func:`verdict`)
   compares the two choices on the fresh runs.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from rftc.designer.errors import SpecError
from rftc.sweeps.engine import Rows, Work
from rftc.sweeps.plan import PointSpec, build_point
from rftc.sweeps.stats import point_stats
from rftc.tuning.families import FAMILIES, Bounds, overrides, suggest, warm_start

FRONT_MAX = 8  # front points per family re-run on fresh realisations
ROUGHNESS_SLACK = 1.5  # the search keeps to roughness <= ROUGHNESS_SLACK * R (1.0 gave the same 2^14 tune)
ENQUEUED = 2  # linear points enqueued into the finite-time study
WARM_MIN_BUDGET = 20  # below this budget the studies start from TPE's own random trials alone
FRESH_STREAM = 24  # fresh realisations come from SeedSequence([seed, FRESH_STREAM])

REFINE_SHARE = 0.4  # of each family's budget: the local refinement after the TPE search
REFINE_MIN_BUDGET = 20  # below this budget TPE has it all
REFINE_STEPS = (1.26, 1.12, 1.06)  # the local grid's factor on ω_o and ω_c, stage by stage
CAP_AIM = 0.95  # to_cap scales a design's bandwidths towards roughness CAP_AIM·R
#: a stage of the local grid: the 8 neighbours of the centre (in powers of the stage's factor), axial first
NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1))
VALIDATE = 4  # candidates per family run on more realisations before the choice
VALIDATION_FACTOR = 2  # ... on VALIDATION_FACTOR·K more (K + 2K = 12 at the default K = 4)
PENALTY = 10.0  # the refinement's score: peak × (1 + PENALTY · excess of roughness over the cap, relative)
INFEASIBLE = 1e6

Evaluate = Callable[[Work], Rows]
Progress = Callable[[str, int, int], None]  # (stage, its runs done, its runs): a stage's total is fixed when it starts


def split(budget: int) -> tuple[int, int]:
    """(TPE trials, local refinement trials) of a family's budget."""
    refine = int(REFINE_SHARE * budget) if budget >= REFINE_MIN_BUDGET else 0
    return budget - refine, refine


def candidates(designs: list[Design], cap: float, most: int) -> list[Design]:
    """The ``most`` feasible designs of least :func:`score` at the cap, one per design (overrides)."""
    out: list[Design] = []
    for d in sorted((d for d in designs if d.feasible()), key=lambda d: score(d, cap)):
        if all(d.overrides != o.overrides for o in out):
            out.append(d)
        if len(out) == most:
            break
    return out


def to_cap(designs: list[Design], cap: float, bounds: Bounds, most: int) -> list[dict[str, Any]]:
    """The ``most`` designs that trade peak error for roughness best (least peak × roughness/R:
    along each front of the bundled spec peak error goes nearly as 1/roughness, exponent 0.9 at
    2^14), each with both bandwidths scaled by CAP_AIM·R/roughness (within 1/2..2 and the bounds),
    the roughness rising about in proportion: the same trade-off, moved to the cap. Designs already
    within 5 % of it are left out."""
    out: list[dict[str, Any]] = []
    usable = [d for d in designs if d.feasible() and 0 < d.median("roughness") < math.inf]
    for d in sorted(usable, key=lambda d: d.median("peak_error") * d.median("roughness") / cap):
        factor = min(max(CAP_AIM * cap / d.median("roughness"), 0.5), 2.0)
        if abs(math.log(factor)) < math.log(1.05):
            continue
        wo = min(max(d.params["omega_o"] * factor, bounds.observer[0]), bounds.observer[1])
        wc = min(max(d.params["omega_c"] * factor, bounds.controller[0]), bounds.controller[1])
        params = {**d.params, "omega_o": wo, "omega_c": wc}
        if all(abs(math.log(params["omega_o"] / o["omega_o"])) + abs(math.log(params["omega_c"] / o["omega_c"])) > 0.05 for o in out):
            out.append(params)
        if len(out) == most:
            break
    return out


def local_grid(centre: dict[str, Any], step: float, bounds: Bounds) -> list[dict[str, Any]]:
    """The centre's neighbours in ω_o × ω_c by factors of ``step`` (within the bounds), the rest as the centre."""
    out = []
    for a, b in NEIGHBOURS:
        wo = min(max(centre["omega_o"] * step**a, bounds.observer[0]), bounds.observer[1])
        wc = min(max(centre["omega_c"] * step**b, bounds.controller[0]), bounds.controller[1])
        out.append({**centre, "omega_o": wo, "omega_c": wc})
    return out


def score(d: Design, cap: float) -> float:
    """The refinement's one objective: the median peak error, raised steeply (and continuously)
    by a median roughness over the cap; INFEASIBLE for a diverged or uncertified design."""
    if not d.feasible():
        return INFEASIBLE
    rough = d.median("roughness")
    return d.median("peak_error") * (1 + PENALTY * max(0.0, rough / cap - 1))


def fresh_seed(seed: int) -> int:
    """The base seed of the fresh realisations: a stream independent of ``seed``'s."""
    return int(np.random.SeedSequence([seed, FRESH_STREAM]).generate_state(1)[0])


@dataclass(frozen=True)
class TuneSettings:
    budget: int  # trials per family
    realisations: int  # K, per trial
    fresh_realisations: int  # K', per fresh re-run
    max_roughness: float
    gain_interval: tuple[Fraction, Fraction]
    seed: int
    batch: int  # trials asked at once
    experiment: int = 1


@dataclass
class Design:
    """One design run: a trial of a family, or the spec as given, or its paper baseline."""

    family: str  # finite-time | linear | given | paper baseline
    number: int  # the trial's number in its study (-1 for the given spec and its baseline)
    params: dict[str, Any]
    overrides: dict[str, object]
    rows: list[dict[str, object]] = field(default_factory=list)  # the search's runs
    fresh: list[dict[str, object]] = field(default_factory=list)  # the fresh re-runs
    gain_rows: dict[str, list[dict[str, object]]] = field(default_factory=dict)  # f -> fresh runs at f
    _stats: dict[tuple[bool, int], dict[str, Any]] = field(default_factory=dict, repr=False, compare=False)

    def stats(self, fresh: bool = False) -> dict[str, Any]:
        """The statistics of the search's runs (or the fresh ones), computed once per count of runs
        (the rows only grow: the fronts compare every pair of trials, thousands of calls)."""
        rows = self.fresh if fresh else self.rows
        key = (fresh, len(rows))
        if key not in self._stats:
            self._stats[key] = point_stats(worst_case(rows))
        return self._stats[key]

    def median(self, metric: str, fresh: bool = False) -> float:
        value = self.stats(fresh)[metric]["median"]
        return math.inf if value is None else float(value)

    def feasible(self, fresh: bool = False) -> bool:
        s = self.stats(fresh)
        return bool(s["runs"]) and s["certified"] and s["stable_fraction"] == 1 and math.isfinite(self.median("peak_error", fresh))

    @property
    def bounded_over_gain(self) -> bool | None:
        if not self.gain_rows:
            return None
        return all(bool(r["stable"]) for rows in self.gain_rows.values() for r in rows)

    @property
    def label(self) -> str:
        return f"{self.family} #{self.number}" if self.number >= 0 else self.family


@dataclass
class TuneResult:
    settings: TuneSettings
    bounds: Bounds
    trials: dict[str, list[Design]]  # family -> its trials
    fronts: dict[str, list[Design]]  # family -> its front (by screening medians, least rough first)
    chosen: dict[str, Design]  # family -> the design chosen at the cap
    given: Design
    baseline: Design
    plant_order: int
    runs: int = 0
    samples: int = 0

    scenarios: list[dict[str, object]] | None = None

    @property
    def verdict(self) -> Verdict:
        v = verdict(self.chosen["finite-time"], self.chosen["linear"])
        return dataclasses.replace(v, scope=f", worst case over {len(self.scenarios)} plants of the uncertainty set" if self.scenarios else "")


def worst_case(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """One row per realisation: the worst over the uncertainty set's scenarios (rows tagged
    ``scenario``; untagged rows are the nominal plant alone and pass through). Worst: the
    largest peak error, roughness and max |u|, bounded only if every scenario was; a diverged
    scenario makes the realisation's row diverged."""
    if not rows or "scenario" not in rows[0]:
        return rows
    by_k: dict[int, list[dict[str, object]]] = {}
    for r in rows:
        by_k.setdefault(int(r["realisation"]), []).append(r)  # type: ignore[call-overload]
    out = []
    for k, group in sorted(by_k.items()):
        row = dict(group[0])
        row.pop("scenario", None)
        row["stable"] = all(bool(r["stable"]) for r in group)
        row["diverged"] = any(bool(r["diverged"]) for r in group)
        row["certified"] = all(bool(r["certified"]) for r in group)
        for metric in ("peak_error", "roughness", "max_abs_u", "band_width", "rms_error"):
            values = [float(r[metric]) for r in group]  # type: ignore[arg-type]
            row[metric] = math.nan if any(math.isnan(v) for v in values) else max(values)
        row["realisation"] = k
        out.append(row)
    return out


def pareto(designs: list[Design], fresh: bool = False) -> list[Design]:
    """The feasible designs no other feasible one beats in both median peak error and median roughness."""
    pts = [d for d in designs if d.feasible(fresh)]

    def key(d: Design) -> tuple[float, float]:
        return d.median("peak_error", fresh), d.median("roughness", fresh)

    front = [d for d in pts if not any(key(o)[0] <= key(d)[0] and key(o)[1] <= key(d)[1] and key(o) != key(d) for o in pts)]
    unique: dict[tuple[float, float], Design] = {}
    for d in front:
        unique.setdefault(key(d), d)
    return sorted(unique.values(), key=lambda d: key(d)[1])


def thin(front: list[Design], keep: list[Design], most: int) -> list[Design]:
    """At most ``most`` points of ``front`` (least rough first), ``keep`` among them, spread over its length."""
    if len(front) <= most:
        return front
    idx = {int(round(i)) for i in np.linspace(0, len(front) - 1, most - len(keep))}
    chosen = {id(front[i]) for i in idx} | {id(k) for k in keep}
    return [d for d in front if id(d) in chosen]


def choose(front: list[Design], cap: float) -> Design:
    """The front point with the least screening median peak error under the cap (least rough when none is)."""
    under = [d for d in front if d.median("roughness") <= cap]
    if under:
        return min(under, key=lambda d: d.median("peak_error"))
    return min(front, key=lambda d: d.median("roughness"))


@dataclass(frozen=True)
class Verdict:
    """The families compared at the cap on the fresh runs (common random numbers: paired)."""

    winner: str  # finite-time | linear | tie
    ratio: float  # median over realisations of peak(linear)/peak(finite-time), > 1 when finite time is smaller
    q1: float
    q3: float
    recommended: str  # the family whose design tuned.toml holds
    scope: str = ""  # ", worst case over the uncertainty set" when there is one

    def words(self, ft: Design, lin: Design, cap: float) -> str:
        pe = "peak_error"
        if ft.overrides == lin.overrides:
            return (
                f"At roughness ≤ {cap:g} the finite-time search found nothing better than the linear design it contains: both choices are the "
                f"tuned linear design (median peak error {lin.median(pe, True):.3g}° on {len(worst_case(lin.fresh))} fresh realisations{self.scope}); rftc recommends it."
            )
        head = (
            f"At roughness ≤ {cap:g}, on {len(worst_case(lin.fresh))} fresh realisations{self.scope}, the tuned finite-time design's median peak error is "
            f"{ft.median(pe, True):.3g}° (roughness {ft.median('roughness', True):.3g}) and the tuned linear design's {lin.median(pe, True):.3g}° "
            f"(roughness {lin.median('roughness', True):.3g}); realisation by realisation, "
            f"linear/finite-time = {self.ratio:.3g} (median, quartiles {self.q1:.3g}–{self.q3:.3g})."
        )
        if self.winner == "finite-time":
            return head + " Finite time wins beyond the spread (the quartiles are above 1): rftc recommends the finite-time design."
        if self.winner == "linear":
            return head + " The linear design wins beyond the spread (the quartiles are below 1): rftc recommends the linear design."
        return head + " The two are within the spread (the quartiles straddle 1): rftc recommends the simpler linear design."


def verdict(ft: Design, lin: Design) -> Verdict:
    """Who wins at the cap: the paired ratio linear/finite-time over the fresh realisations, beyond its quartiles."""
    by_k = {int(r["realisation"]): r for r in worst_case(ft.fresh)}  # type: ignore[call-overload]
    ratios = []
    for r in worst_case(lin.fresh):
        other = by_k.get(int(r["realisation"]))  # type: ignore[call-overload]
        a, b = (float(other["peak_error"]) if other else math.nan), float(r["peak_error"])  # type: ignore[arg-type]
        ratios.append(b / a if a > 0 and math.isfinite(a) and math.isfinite(b) else math.nan)
    finite = [x for x in ratios if math.isfinite(x)]
    if not ft.feasible(True) and lin.feasible(True):
        return Verdict("linear", math.nan, math.nan, math.nan, "linear")
    if not lin.feasible(True) and ft.feasible(True):
        return Verdict("finite-time", math.nan, math.nan, math.nan, "finite-time")
    if not finite:
        return Verdict("tie", math.nan, math.nan, math.nan, "linear")
    q1, med, q3 = (float(x) for x in np.percentile(finite, [25, 50, 75]))
    if q1 > 1:
        return Verdict("finite-time", med, q1, q3, "finite-time")
    if q3 < 1:
        return Verdict("linear", med, q1, q3, "linear")
    return Verdict("tie", med, q1, q3, "linear")


def _quiet_optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def sqlite_storage(url: str) -> Any:
    """Optuna's RDB storage on ``url``; on SQLite without waiting for the disk at each commit
    (``PRAGMA synchronous = OFF``: a tune commits a thousand times, and at each one SQLite's
    default waits for the disk; a killed tune keeps every commit, only a crash of the machine
    itself could lose the file, and then the tune is run again)."""
    optuna = _quiet_optuna()
    storage = optuna.storages.RDBStorage(url)
    if url.startswith("sqlite:"):
        from sqlalchemy import event

        def fast(connection: Any, _record: Any) -> None:
            connection.execute("PRAGMA synchronous = OFF")

        event.listen(storage.engine, "connect", fast)
        storage.engine.dispose()  # the connections made before the listener: new ones get it
    return storage


class Tuner:
    """The two studies on ``storage`` (an Optuna storage URL) and their runs through ``evaluate``."""

    def __init__(
        self,
        base: dict[str, Any],
        fixed: dict[str, object],
        settings: TuneSettings,
        evaluate: Evaluate,
        storage: str,
        plan: dict[str, Any],
        resume: bool,
        scenarios: list[dict[str, object]] | None = None,
    ) -> None:
        self.base, self.fixed, self.settings, self.evaluate = base, fixed, settings, evaluate
        #: the uncertainty set: rig overrides per scenario (None: the spec's plant alone); a
        #: design's score is its worst case over them, realisation by realisation (worst_case)
        self.scenarios = scenarios
        self.storage, self.plan, self.resume = sqlite_storage(storage), plan, resume
        probe = build_point(0, base, fixed).spec
        assert probe.rig is not None
        self.plant_order = probe.n
        self.bounds = Bounds.derive(float(probe.ts), probe.rig.sensor.delay)
        self.spec_m, self.spec_iota_x, self.spec_rho = probe.m, float(-probe.observer.iota * probe.N), float(probe.controller.rho)
        self.next_point = 0
        self.runs = self.samples = 0
        # the searched polynomials replace the spec's, whatever form it states them in
        self.search_base = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
        for where in ("controller", "observer"):
            for key in ("gains", "poles"):
                self.search_base.get(where, {}).pop(key, None)

    def point(self, over: dict[str, object], base: dict[str, Any] | None = None) -> PointSpec:
        point = build_point(self.next_point, self.search_base if base is None else base, {**self.fixed, **over})
        self.next_point += 1
        return point

    def points(self, over: dict[str, object], base: dict[str, Any] | None = None) -> list[tuple[int | None, PointSpec]]:
        """(scenario, point) of a design: one per scenario of the uncertainty set, or the spec's plant alone."""
        if self.scenarios is None:
            return [(None, self.point(over, base))]
        return [(i, self.point({**over, **scen}, base)) for i, scen in enumerate(self.scenarios)]

    def _run_design(
        self, over: dict[str, object], rows: list[dict[str, object]], base: dict[str, Any] | None = None
    ) -> list[tuple[int | None, PointSpec, list[dict[str, object]]]]:
        return [(i, p, rows) for i, p in self.points(over, base)]

    def _run_scenarios(self, jobs: list[tuple[int | None, PointSpec, list[dict[str, object]]]], ks: list[int], seed: int) -> None:
        """Run every (scenario, point, rows to fill) over realisations ``ks`` in one engine call."""
        if not jobs:
            return
        sink = {p.index: (scen, rows) for scen, p, rows in jobs}
        work = Work([p for _, p, _ in jobs], {p.index: list(ks) for _, p, _ in jobs}, self.settings.experiment, seed)
        for row in self.evaluate(work):
            scen, rows = sink[int(row["point"])]  # type: ignore[call-overload]
            rows.append({k: v for k, v in row.items() if k != "point"} | ({} if scen is None else {"scenario": scen}))
            self.runs += 1
            self.samples += int(row["samples"])  # type: ignore[call-overload]
        for _, _, rows in jobs:
            rows.sort(key=lambda r: (int(r["realisation"]), int(r.get("scenario", 0))))  # type: ignore[call-overload]

    def _study(self, name: str, sampler: Any, directions: list[str]) -> Any:
        optuna = _quiet_optuna()
        exists = name in {x.study_name for x in optuna.get_all_study_summaries(self.storage)}
        if exists and not self.resume:
            raise SpecError("--output", f"holds a tune ({name} study in tune.db); pass --resume to continue it or --force to start again")
        study = optuna.create_study(study_name=name, storage=self.storage, sampler=sampler, directions=directions, load_if_exists=True)
        if exists:
            stored = study.user_attrs.get("plan")
            if stored != self.plan:
                changed = sorted(k for k in set(stored or {}) | set(self.plan) if (stored or {}).get(k) != self.plan.get(k))
                raise SpecError("--resume", f"tune.db holds another tune (differs in {', '.join(changed) or 'everything'}); use a new --output or --force")
        else:
            study.set_user_attr("plan", self.plan)
        for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)):
            if t.state == optuna.trial.TrialState.RUNNING:  # asked by a tune that was killed before it told
                study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        return study

    def _told(self, study: Any) -> list[Any]:
        return [t for t in study.get_trials(deepcopy=False) if "rows" in t.user_attrs or "spec_error" in t.user_attrs]

    def _drive(
        self, study: Any, family: str, target: int, stage: str, tell: Callable[[Any, Any, Design], None], progress: Progress, total: int | None = None
    ) -> None:
        """Ask, run (one engine call per batch) and tell ``study``'s trials until ``target`` are told
        (progress reported against ``total`` trials, the stage's, default ``target``)."""
        optuna = _quiet_optuna()
        s = self.settings
        per = s.realisations * len(self.scenarios or [None])  # runs per trial
        whole = (total or target) * per
        while (done := len(self._told(study))) < target:
            progress(stage, done * per, whole)
            asked = []
            for _ in range(min(s.batch, target - done)):
                trial = study.ask()
                params = suggest(trial, family, self.bounds)
                try:
                    rows: list[dict[str, object]] = []
                    asked.append((trial, self._run_design(overrides(params, self.plant_order), rows), rows))
                except SpecError as exc:
                    trial.set_user_attr("spec_error", str(exc))
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
            self._run_scenarios([job for _, jobs, _ in asked for job in jobs], list(range(s.realisations)), s.seed)
            for trial, _jobs, rows in asked:
                trial.set_user_attr("rows", rows)
                tell(study, trial, Design(family, trial.number, {}, {}, rows))
        progress(stage, target * per, whole)

    def _designs(self, study: Any, family: str, first: int = 0) -> list[Design]:
        out = []
        for t in self._told(study):
            if "rows" not in t.user_attrs:
                continue
            params = dict(t.params)
            if family == "linear":
                params.pop("iota_x", None)
                params.pop("rho", None)
            out.append(Design(family, first + t.number, params, overrides(params, self.plant_order), list(t.user_attrs["rows"])))
        return out

    def search(self, family: str, enqueue: list[dict[str, Any]], progress: Progress) -> list[Design]:
        """Run ``family``'s TPE study up to its share of the budget; every told trial as a Design."""
        optuna = _quiet_optuna()
        s = self.settings
        target, _ = split(s.budget)
        sampler = optuna.samplers.TPESampler(
            seed=s.seed + FAMILIES.index(family),
            multivariate=True,
            constant_liar=True,
            n_startup_trials=max(4, min(10, s.budget // 4)),
        )
        study = self._study(f"rftc-{family}", sampler, ["minimize", "minimize"])
        if not self._told(study):
            for params in enqueue:
                study.enqueue_trial(params, skip_if_exists=True)
        cap = ROUGHNESS_SLACK * s.max_roughness

        def tell(study: Any, trial: Any, d: Design) -> None:
            feasible = d.feasible()
            rough = d.median("roughness")
            # Optuna's constraint: <= 0 is feasible (bounded, certified, roughness within the slack of the cap)
            trial.set_constraint("infeasible", 0.0 if feasible and rough <= cap else 1.0 + (rough - cap if math.isfinite(rough) else 1.0))
            study.tell(trial, [d.median("peak_error"), rough] if feasible else [1e6, 1e6])

        self._drive(study, family, target, f"{family} search", tell, progress)
        return self._designs(study, family)[:target]

    def refine(self, family: str, searched: list[Design], progress: Progress) -> list[Design]:
        """The rest of ``family``'s budget: first the TPE trials that trade peak error for
        roughness best, scaled to the cap (:func:`to_cap`), then local 3 × 3 grids in the two
        bandwidths around the best design so far (:func:`score`), finer at each stage
        (``REFINE_STEPS``), the other parameters the centre's; its trials as Designs (numbered
        after the TPE trials). Every stage follows from the trials before it, so a resume
        enqueues the same ones."""
        optuna = _quiet_optuna()
        s = self.settings
        first, target = split(s.budget)
        if not target or not searched:
            return []
        cap = s.max_roughness
        study = self._study(f"rftc-{family}-refine", optuna.samplers.RandomSampler(seed=s.seed), ["minimize"])

        def tell(study: Any, trial: Any, d: Design) -> None:
            study.tell(trial, score(d, cap))

        scaled = to_cap(searched, cap, self.bounds, min(target, len(NEIGHBOURS)))
        for params in scaled:
            study.enqueue_trial(params, skip_if_exists=True)
        self._drive(study, family, len(scaled), f"{family} refinement", tell, progress, target)
        while len(refined := self._designs(study, family, first)) < target:
            stage = (len(refined) - len(scaled)) // len(NEIGHBOURS)
            centre = min(searched + refined, key=lambda d: score(d, cap))
            for params in local_grid(centre.params, REFINE_STEPS[min(stage, len(REFINE_STEPS) - 1)], self.bounds):
                study.enqueue_trial(params, skip_if_exists=True)
            self._drive(study, family, min(target, len(scaled) + (stage + 1) * len(NEIGHBOURS)), f"{family} refinement", tell, progress, target)
        return self._designs(study, family, first)[:target]

    def validate(self, trials: dict[str, list[Design]], progress: Progress) -> dict[str, Design]:
        """The choice per family: its ``VALIDATE`` best trials at the cap (:func:`score`) run on
        ``VALIDATION_FACTOR``·K more realisations of the search's stream (not the fresh ones), then
        :func:`choose` on all their runs; the finite-time family's candidates include the linear
        choice (the family contains it), so its choice is never worse on these runs."""
        s = self.settings
        cap = s.max_roughness
        cands = {f: candidates(trials[f], cap, VALIDATE) for f in FAMILIES}
        jobs = [job for f in FAMILIES for d in cands[f] for job in self._run_design(d.overrides, d.rows)]
        ks = list(range(s.realisations, (1 + VALIDATION_FACTOR) * s.realisations))
        progress("validation", 0, len(jobs) * len(ks))
        self._run_scenarios(jobs, ks, s.seed)
        progress("validation", len(jobs) * len(ks), len(jobs) * len(ks))
        lin = choose(cands["linear"], cap)
        ft = choose([*cands["finite-time"], lin], cap)
        if ft is lin:  # the finite-time trial of the same design (enqueued from the linear study), when there is one
            ft = next((d for d in cands["finite-time"] if d.overrides == lin.overrides), lin)
        return {"finite-time": ft, "linear": lin}

    def run(self, progress: Progress = lambda stage, done, total: None) -> TuneResult:
        s = self.settings
        trials: dict[str, list[Design]] = {}
        warm = {f: warm_start(f, self.bounds, self.spec_m, self.spec_iota_x, self.spec_rho) if s.budget >= WARM_MIN_BUDGET else [] for f in FAMILIES}
        searched = self.search("linear", warm["linear"], progress)
        trials["linear"] = searched + self.refine("linear", searched, progress)
        lin_front = pareto(trials["linear"])
        seeds = [choose(lin_front, s.max_roughness)] if lin_front else []
        seeds += [d for d in lin_front if d not in seeds][: ENQUEUED - len(seeds)]
        searched = self.search("finite-time", [{**d.params, "iota_x": 0.0, "rho": 1.0} for d in seeds] + warm["finite-time"], progress)
        trials["finite-time"] = searched + self.refine("finite-time", searched, progress)
        fronts = {f: pareto(trials[f]) for f in FAMILIES}
        if not all(fronts.values()):
            empty = [f for f in FAMILIES if not fronts[f]]
            raise SpecError("--budget", f"no {' or '.join(empty)} trial stayed bounded and certified; raise the budget or check the spec's rig", s.budget)
        chosen = self.validate(trials, progress)
        for f in FAMILIES:
            if chosen[f] not in fronts[f]:  # a candidate the search's few realisations had put off the front
                fronts[f] = sorted([*fronts[f], chosen[f]], key=lambda d: d.median("roughness"))
        given = Design("given", -1, {}, {})
        baseline = Design("paper baseline", -1, {}, {"variant": "baseline"})
        jobs = self._run_design({}, given.fresh, self.base) + self._run_design({"variant": "baseline"}, baseline.fresh, self.base)
        ran: set[int] = set()
        for f in FAMILIES:
            fronts[f] = thin(fronts[f], [chosen[f]], FRONT_MAX)
            for d in fronts[f]:
                if id(d) not in ran:
                    ran.add(id(d))
                    jobs += self._run_design(d.overrides, d.fresh)
        for f in FAMILIES:
            if f != FAMILIES[0] and chosen[f] is chosen[FAMILIES[0]]:
                continue  # one design chosen for both: its runs at the interval's ends once
            for g in s.gain_interval:
                rows: list[dict[str, object]] = []
                chosen[f].gain_rows[str(g)] = rows
                jobs.append((None, self.point({**chosen[f].overrides, "gain_factor": str(g)}), rows))  # the spec's plant
        progress("fresh re-runs", 0, len(jobs) * s.fresh_realisations)
        self._run_scenarios(jobs, list(range(s.fresh_realisations)), fresh_seed(s.seed))
        progress("fresh re-runs", len(jobs) * s.fresh_realisations, len(jobs) * s.fresh_realisations)
        return TuneResult(s, self.bounds, trials, fronts, chosen, given, baseline, self.plant_order, self.runs, self.samples, self.scenarios)
