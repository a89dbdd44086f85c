"""rftc tune: the families' space and bounds, the fronts and the verdict, the Optuna studies and
their resume (on a fake evaluator), the command's input checks, and one real tune on a short run."""

from __future__ import annotations

import json
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import pytest

from rftc.cli import main
from rftc.commands.tune import _design_json
from rftc.designer.design import derive
from rftc.designer.errors import SpecError
from rftc.designer.powers import iota_conditions
from rftc.designer.spec.model import load_spec
from rftc.sweeps.plan import build_point
from rftc.tuning.families import IOTA_SCALE, Bounds, edges, overrides, snap_iota, warm_start
from rftc.tuning.search import Design, Tuner, TuneSettings, pareto, verdict, worst_case

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper-manipulator.toml"


@pytest.mark.parametrize("big_n", [3, 4, 5, 6])
def test_snapped_iota_obeys_the_parity_rule_and_the_range_and_reaches_the_linear_edge(big_n):
    for k in range(200):
        x = IOTA_SCALE[0] + (IOTA_SCALE[1] - IOTA_SCALE[0]) * k / 199
        iota = snap_iota(x, big_n)
        assert all(c.holds for c in iota_conditions(iota, big_n, relax_parity=False)), (x, iota)
        if iota:
            assert abs(float(iota) * big_n + x) < 0.5 * x  # near −x/N
    assert snap_iota(0.0, big_n) == 0
    assert snap_iota(0.95, big_n) == Fraction(-2, 2 * big_n + 1)  # the largest |ι| the rule allows


def test_bounds_come_from_the_period_and_the_sensor_delay():
    b = Bounds.derive(1e-4, 0)
    assert b.observer[1] == pytest.approx(1e4) and b.observer[0] == pytest.approx(10)  # 1/Ts (Euler's deadbeat), /1000
    assert b.controller == pytest.approx((5, 1e4 / 3))
    assert Bounds.derive(1e-4, 2).observer[1] == pytest.approx(1e4 / 3)  # a 2-sample delay: 1/(3 Ts)


def test_the_warm_start_is_the_papers_shape_on_a_bandwidth_grid_the_same_in_both_families():
    b = Bounds.derive(1e-4, 0)
    lin, ft = warm_start("linear", b, 3, 2 / 3, 0.7), warm_start("finite-time", b, 3, 2 / 3, 0.7)
    assert len(lin) == len(ft) == 9
    flat = [x for p in sorted(lin, key=lambda p: (p["omega_o"], p["omega_c"])) for x in (p["omega_o"], p["omega_c"])]
    assert flat == pytest.approx([x for wo in (100, 300, 1000) for wc in (50, 150, 500) for x in (wo, wc)])
    assert all(p["zeta_o"] == p["zeta_c"] == p["kappa_ratio"] == 1 and p["m"] == 3 and "rho" not in p for p in lin)
    assert all({k: v for k, v in f.items() if k not in ("iota_x", "rho")} == q for f, q in zip(ft, lin))
    spec = build_point(0, tomllib.loads(EXAMPLE.read_text()), overrides(ft[0], 2)).spec
    assert spec.observer.iota == Fraction(-2, 15) and spec.controller.rho == Fraction(7, 10)  # the spec's own ι and ρ


def _params(**kw):
    p = {"m": 3, "omega_o": 300.0, "zeta_o": 1.0, "kappa_ratio": 1.0, "omega_c": 80.0, "zeta_c": 1.0, "iota_x": 0.4, "rho": 0.8}
    return {**p, **kw}


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_every_family_point_is_a_valid_spec_with_the_stated_poles(m):
    base = tomllib.loads(EXAMPLE.read_text())
    ft = build_point(0, base, overrides(_params(m=m), 2)).spec
    assert ft.m == m and ft.observer.iota < 0 and ft.controller.rho == Fraction(4, 5)
    assert ft.observer.poles.bandwidth == 300 and ft.controller.poles.bandwidth == 80
    lin = {k: v for k, v in _params(m=m).items() if k not in ("iota_x", "rho")}
    spec = build_point(1, base, overrides(lin, 2)).spec
    assert spec.observer.iota == 0 and spec.controller.rho == 1 and derive(spec).certified


def test_edges_name_a_parameter_on_a_bound_but_not_the_finite_time_familys_linear_member():
    b = Bounds.derive(1e-4, 0)
    assert edges(_params(), "finite-time", b, 2) == []
    assert any("ω_o" in e and "upper" in e for e in edges(_params(omega_o=1e4), "finite-time", b, 2))
    assert edges(_params(omega_o=3000.0), "linear", b, 2) == []  # the old top (ω·Ts = 0.3) is inside the range now
    assert any("ζ_c" in e and "lower" in e for e in edges(_params(zeta_c=0.25), "linear", b, 2))
    assert edges(_params(iota_x=0.0, rho=1.0), "finite-time", b, 2) == []  # ι = 0, ρ = 1: the linear design it contains
    assert any("ρ" in e for e in edges(_params(rho=0.5), "finite-time", b, 2))
    assert any("m = 4" in e for e in edges(_params(m=4), "linear", b, 2))


def _row(k: int, peak: float, rough: float = 0.1, stable: bool = True) -> dict[str, object]:
    return {
        "realisation": k,
        "seed": k,
        "offset_counts": 0.5,
        "noise_seed": -1,
        "stable": stable,
        "diverged": False,
        "peak_error": peak,
        "band_min": -peak,
        "band_max": peak,
        "roughness": rough,
        "band_width": peak,
        "rms_error": peak / 2,
        "max_abs_u": 1.0,
        "certified": True,
        "samples": 10,
        "seconds": 0.0,
    }


def _design(family, peaks, rough=0.1, over=None):
    rows = [_row(k, p, rough) for k, p in enumerate(peaks)]
    return Design(family, 0, {}, over if over is not None else {"family": family}, rows, list(rows))


def test_pareto_keeps_only_the_designs_nothing_beats_in_both():
    a, b, c = _design("linear", [1.0], 0.1), _design("linear", [0.5], 0.3), _design("linear", [0.8], 0.4)  # c: b beats it in both
    unstable = Design("linear", 0, {}, {}, [_row(0, 0.01, 0.01, stable=False)])
    assert pareto([a, b, c, unstable]) == [a, b]


def test_the_verdict_says_linear_unless_finite_time_wins_beyond_the_spread():
    lin = _design("linear", [0.02, 0.021, 0.019, 0.022, 0.02, 0.018, 0.021, 0.02])
    ft_far_better = _design("finite-time", [x / 3 for x in [0.02, 0.021, 0.019, 0.022, 0.02, 0.018, 0.021, 0.02]])
    v = verdict(ft_far_better, lin)
    assert v.winner == v.recommended == "finite-time" and v.ratio == pytest.approx(3)
    mixed = _design("finite-time", [0.015, 0.025, 0.018, 0.026, 0.017, 0.024, 0.019, 0.023])  # better on half, worse on half
    v = verdict(mixed, lin)
    assert v.winner == "tie" and v.recommended == "linear" and v.q1 < 1 < v.q3
    worse = _design("finite-time", [x * 2 for x in [0.02, 0.021, 0.019, 0.022, 0.02, 0.018, 0.021, 0.02]])
    assert verdict(worse, lin).winner == "linear"


def _tuner(tmp_path, score, budget=8, resume=False, plan=None, calls=None):
    """A tuner whose runs are a function of the trial's spec (no simulation), on an SQLite study in tmp_path."""
    base = tomllib.loads(EXAMPLE.read_text())

    def evaluate(work):
        by_index = {p.index: p for p in work.points}
        if calls is not None:
            calls.append(sum(len(v) for v in work.pending.values()))
        return [{"point": i, **_row(k, *score(by_index[i].spec))} for i, ks in work.pending.items() for k in ks]

    settings = TuneSettings(budget, 2, 3, 0.35, (Fraction(85, 100), Fraction(6, 5)), 1, 4)
    return Tuner(base, {}, settings, evaluate, f"sqlite:///{tmp_path / 'tune.db'}", plan or {"p": 1}, resume)


def _linear_best_score(spec):
    """Every finite-time design is worse; the linear one is best at ω_o = 400."""
    linear = spec.observer.iota == 0 and spec.controller.rho == 1
    peak = 0.01 * (1 + abs(math.log(float(spec.observer.poles.bandwidth) / 400))) * (1 if linear else 3)
    return peak, 0.1


def test_the_finite_time_family_is_never_worse_than_the_linear_family_it_contains(tmp_path):
    result = _tuner(tmp_path, _linear_best_score).run()
    ft, lin = result.chosen["finite-time"], result.chosen["linear"]
    assert ft.median("peak_error") <= lin.median("peak_error")  # the linear best, enqueued, is a finite-time trial
    assert len(result.trials["finite-time"]) == len(result.trials["linear"]) == 8  # the same budget
    assert result.verdict.recommended == "linear"
    assert len(lin.fresh) == 3 and set(lin.gain_rows) == {"17/20", "6/5"}


def test_finite_time_that_wins_everywhere_is_recommended(tmp_path):
    def ft_wins(spec):
        return (0.01 if spec.observer.iota != 0 else 0.05), 0.1

    result = _tuner(tmp_path, ft_wins).run()
    assert result.verdict.winner == "finite-time" and result.verdict.ratio == pytest.approx(5)


def test_the_worst_case_is_taken_realisation_by_realisation_over_the_plants():
    rows = [
        {**_row(0, 0.01), "scenario": 0},
        {**_row(0, 0.03, 0.2), "scenario": 1},
        {**_row(1, 0.02), "scenario": 0},
        {**_row(1, 0.01, stable=False), "scenario": 1},
    ]
    worst = worst_case(rows)
    assert [(r["realisation"], r["peak_error"], r["roughness"], r["stable"]) for r in worst] == [(0, 0.03, 0.2, True), (1, 0.02, 0.1, False)]


def test_a_robust_tune_scores_each_design_by_its_worst_plant(tmp_path):
    scenarios = [{}, {"rig.inertia_ratio": "1/2"}, {"rig.inertia_ratio": "2"}]

    def heavier_is_worse(spec):
        return 0.01 * float(spec.rig.inertia_ratio) * (1 + abs(math.log(float(spec.observer.poles.bandwidth) / 400))), 0.1

    tuner = _tuner(tmp_path, heavier_is_worse)
    tuner.scenarios = scenarios
    result = tuner.run()
    lin = result.chosen["linear"]
    assert len(lin.fresh) == 3 * 3  # three plants, three fresh realisations
    bw = float(lin.overrides["observer.poles"]["bandwidth"])
    assert lin.median("peak_error", True) == pytest.approx(0.02 * (1 + abs(math.log(bw / 400))))  # M/M0 = 2, the worst
    assert "worst case over 3 plants" in result.verdict.words(result.chosen["finite-time"], lin, 0.35)
    # tune.json states the same worst case, not the median pooled over the plants (0.008·… at M/M0 = 0.8)
    doc = _design_json(lin)
    assert doc["fresh"]["peak_error"]["median"] == pytest.approx(0.02 * (1 + abs(math.log(bw / 400))))
    assert doc["search"]["peak_error"]["median"] == pytest.approx(0.02 * (1 + abs(math.log(bw / 400))))
    assert doc["fresh"]["runs"] == 3


def test_resume_keeps_the_trials_told_and_runs_only_the_rest(tmp_path):
    first = _tuner(tmp_path, _linear_best_score, budget=6).run()
    calls: list[int] = []
    again = _tuner(tmp_path, _linear_best_score, budget=8, resume=True, calls=calls).run()
    before = {d.number: d.overrides for d in first.trials["linear"]}
    after = {d.number: d.overrides for d in again.trials["linear"]}
    assert all(after[k] == v for k, v in before.items()) and len(after) == 8
    search_runs = sum(calls[:-2])  # the last two calls are the validation and the fresh re-runs
    assert search_runs == 2 * 2 * 2  # two new trials per family, two realisations each
    with pytest.raises(SpecError, match="another tune"):
        _tuner(tmp_path, _linear_best_score, budget=8, resume=True, plan={"p": 2}).run()
    with pytest.raises(SpecError, match="holds a tune"):
        _tuner(tmp_path, _linear_best_score, budget=8).run()


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--sensor", "encoder"], "--sensor"),
        (["--sensor", "encoder:1"], "--sensor"),
        (["--sensor", "encoder:" + "9" * 5000], "--sensor"),
        (["--sensor", "noise:-1"], "--sensor"),
        (["--sensor", "encoder:12", "--seed", "-1"], "--seed"),
        (["--sensor", "encoder:12", "--seed", str(2**40)], "--seed"),
        (["--sensor", "encoder:12", "--budget", "2"], "--budget"),
        (["--sensor", "encoder:12", "--realisations", "0"], "--realisations"),
        (["--sensor", "encoder:12", "--realisations", "1000000000"], "--realisations"),
        (["--sensor", "encoder:12", "--max-roughness", "nan"], "--max-roughness"),
        (["--sensor", "encoder:12", "--gain-interval", "1.1:2"], "--gain-interval"),
        (["--sensor", "encoder:12", "--resume"], "--resume"),
        (["--sensor", "encoder:12", "--inertia-ratio", "2:0.5"], "--inertia-ratio"),
        (["--sensor", "encoder:12", "--friction", "x"], "--friction"),
        (["--sensor", "encoder:12", "--inertia-ratio", "0:2"], "--inertia-ratio"),
    ],
)
def test_bad_tune_input_exits_2_in_one_line_and_writes_nothing(tmp_path, capsys, extra, field):
    out = tmp_path / "t"
    assert main(["tune", str(EXAMPLE), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rftc tune: {field}"), err
    assert not out.exists()


@pytest.mark.parametrize("command", ["tune", "sweep"])
@pytest.mark.parametrize("workers", ["0", "-3"])
def test_workers_below_one_exit_2_before_any_cluster_starts(tmp_path, capsys, monkeypatch, command, workers):
    import rftc.sweeps.engine

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    # `workers or default_workers()` would take 0 for "every core": the check must come first
    monkeypatch.setattr(rftc.sweeps.engine, "dask_client", no_cluster)
    out = tmp_path / "t"
    extra = ["--sensor", "encoder:12", "--budget", "4", "--realisations", "1"] if command == "tune" else []
    assert main([command, str(EXAMPLE), "--workers", workers, "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rftc {command}: --workers"), err
    assert not out.exists()


@pytest.mark.slow
def test_a_small_real_tune_writes_two_loadable_specs_and_a_second_tune_is_told_to_resume(tmp_path, capsys, monkeypatch):
    text = EXAMPLE.read_text().replace("duration = 6 ", 'duration = "2.5" ')
    spec = tmp_path / "short.toml"
    spec.write_text(text)
    out = tmp_path / "tune"
    args = [
        "tune",
        str(spec),
        "--sensor",
        "encoder:12",
        "--budget",
        "4",
        "--realisations",
        "1",
        "--fresh-realisations",
        "2",
        "--workers",
        "2",
        "--seed",
        "4",
        "-o",
        str(out),
    ]
    assert main(args) == 0
    doc = json.loads((out / "tune.json").read_text())
    assert doc["verdict"]["recommended"] in ("linear", "finite-time") and len(doc["trials"]["linear"]) == len(doc["trials"]["finite-time"]) == 4
    for name in ("tuned.toml", "tuned-linear.toml"):
        tuned = load_spec(out / name)  # a valid spec, certified, for the sensor, with its tuned linear peer
        assert derive(tuned).certified and tuned.rig.sensor.bits == 12
        assert tuned.comparison is not None and tuned.comparison.kind == "tuned-linear"
        peer = tuned.comparison_peer()
        assert peer.observer.iota == 0 and peer.controller.rho == 1 and derive(peer).certified
    lin = load_spec(out / "tuned-linear.toml")
    assert lin.observer.iota == 0 and lin.controller.rho == 1
    assert (out / "tuned.toml").read_text().startswith("# Generated by rftc tune")
    for name in ("tune.md", "tune.html", "runs.csv", "figures/tune_pareto.png", "tune.db"):
        assert (out / name).is_file()
    capsys.readouterr()
    import rftc.sweeps.engine

    monkeypatch.setattr(rftc.sweeps.engine, "dask_client", None)  # refused before any cluster starts
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds a tune (tune.db); pass --resume" in err, err


def _bowl(spec):
    """A smooth bowl in both bandwidths (the linear family best at ω_o = 437, ω_c = 152), the finite-time family 3x worse."""
    linear = spec.observer.iota == 0 and spec.controller.rho == 1
    wo, wc = float(spec.observer.poles.bandwidth), float(spec.controller.poles.bandwidth)
    return 0.01 * (1 + math.log(wo / 437) ** 2 + math.log(wc / 152) ** 2) * (1 if linear else 3), 0.1


def test_the_refinement_takes_its_share_of_the_budget_and_improves_on_the_tpe_stage(tmp_path):
    from rftc.tuning.search import split

    assert split(40) == (24, 16) and split(19) == (19, 0)  # 40 % to the local refinement from a budget of 20 on
    stages: list[tuple[str, int, int]] = []
    result = _tuner(tmp_path, _bowl, budget=20).run(lambda stage, done, total: stages.append((stage, done, total)))
    lin = result.trials["linear"]
    tpe, cma = lin[:12], lin[12:]
    assert len(cma) == 8 and [d.number for d in cma] == list(range(12, 20))  # trial numbers go on
    best = min(d.median("peak_error") for d in tpe)
    assert min(d.median("peak_error") for d in cma) < best  # the local stage beats the TPE stage's best on a bowl
    assert len(result.trials["finite-time"]) == 20  # the same budget in both families
    # each stage reports runs with one total, counts that only go up, in this order
    order = ["linear search", "linear refinement", "finite-time search", "finite-time refinement", "validation", "fresh re-runs"]
    assert list(dict.fromkeys(s for s, _, _ in stages)) == order
    for name in order:
        mine = [(d, t) for s, d, t in stages if s == name]
        assert len({t for _, t in mine}) == 1 and [d for d, _ in mine] == sorted(d for d, _ in mine) and mine[-1][0] == mine[-1][1]
    assert {t for s, _, t in stages if s == "linear search"} == {12 * 2}  # 12 trials × K = 2


@pytest.mark.slow
def test_a_refined_tune_resumes_without_running_its_trials_again(tmp_path):
    first = _tuner(tmp_path, _bowl, budget=20).run()
    calls: list[int] = []
    again = _tuner(tmp_path, _bowl, budget=20, resume=True, calls=calls).run()
    assert [d.overrides for d in again.trials["linear"]] == [d.overrides for d in first.trials["linear"]]
    assert len(calls) == 2  # the validation and the fresh re-runs alone


def test_the_choice_is_made_on_more_realisations_and_the_finite_time_one_includes_the_linear_choice(tmp_path):
    """Realisations 0 and 1 (the search's K = 2) flatter ω_o = 150; on the 4 more the validation runs,
    ω_o = 400 is better by far: the choice is the design that is best over all 6 runs."""
    tuner = _tuner(tmp_path, lambda spec: (0.0, 0.1))

    def lucky(work):
        out = []
        for p in work.points:
            wo = float(p.spec.observer.poles.bandwidth)
            linear = p.spec.observer.iota == 0 and p.spec.controller.rho == 1
            for k in work.pending[p.index]:
                peak = (0.5 if k < 2 and abs(wo - 150) < 1 else 1.0) if abs(wo - 400) > 1 else (0.8 if k < 2 else 0.3)
                out.append({"point": p.index, **_row(k, peak * (1 if linear else 2))})
        return out

    tuner.evaluate = lucky
    fixed = {"m": 3, "zeta_o": 1.0, "kappa_ratio": 1.0, "omega_c": 80.0, "zeta_c": 1.0}
    lin = [Design("linear", i, {**fixed, "omega_o": wo}, overrides({**fixed, "omega_o": wo}, 2)) for i, wo in enumerate((150.0, 400.0, 900.0))]
    ft = [Design("finite-time", 0, _params(omega_o=150.0), overrides(_params(omega_o=150.0), 2))]
    for d in lin + ft:
        tuner._run_scenarios(tuner._run_design(d.overrides, d.rows), [0, 1], 1)
    assert min(lin, key=lambda d: d.median("peak_error")).params["omega_o"] == 150  # the search's K alone picks the lucky one
    chosen = tuner.validate({"linear": lin, "finite-time": ft}, lambda *a: None)
    assert chosen["linear"].params["omega_o"] == 400 and len(chosen["linear"].rows) == 6  # 2 + 2·2 realisations
    assert chosen["finite-time"] is chosen["linear"]  # the finite-time trial (2x worse) loses to the linear design it contains


def test_to_cap_scales_the_best_trade_offs_to_the_cap_and_leaves_those_at_it():
    from rftc.tuning.search import to_cap

    b = Bounds.derive(1e-4, 0)

    def design(wo, wc, peak, rough):
        d = _design("linear", [peak] * 4, rough)
        d.params = {"m": 3, "omega_o": wo, "zeta_o": 1.0, "kappa_ratio": 1.0, "omega_c": wc, "zeta_c": 1.0}
        return d

    smooth = design(149.0, 302.0, 0.0163, 0.175)  # peak × roughness/R = 0.00815: the best trade-off
    at_cap = design(238.0, 189.0, 0.0121, 0.34)  # within 5 % of 0.95 R already: left out
    coarse = design(100.0, 50.0, 0.06, 0.05)  # 0.0086: second; scaled by 2 at most
    poor = design(30.0, 20.0, 1.0, 0.01)  # 0.029: last
    out = to_cap([poor, at_cap, coarse, smooth], 0.35, b, 2)
    assert [x for p in out for x in (p["omega_o"], p["omega_c"])] == pytest.approx([149 * 1.9, 302 * 1.9, 200.0, 100.0])  # 0.95·0.35/0.175 = 1.9
    assert all(p["zeta_o"] == 1.0 and p["m"] == 3 for p in out)  # the rest kept
