"""rftc tune: the space it searches, its decision rule, the tuned spec it writes, and a real
tune on a coarse encoder (small budget, short horizon)."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import pytest

from rftc.cli import main
from rftc.designer.design import derive
from rftc.designer.powers import iota_conditions
from rftc.designer.spec import load_spec, parse_spec
from rftc.sweep_plan import put
from rftc.toml_out import dumps
from rftc.tune import Tuner, TuneSettings
from rftc.tune_space import iota_candidates, scaled

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper-manipulator.toml"


def test_every_iota_candidate_is_allowed_by_the_parity_rule():
    cands = iota_candidates(5)
    assert cands[0] == 0 and Fraction(-2, 11) in cands and Fraction(-2, 15) in cands
    assert all(all(c.holds for c in iota_conditions(i, 5, relax_parity=False)) for i in cands)
    assert Fraction(-2, 9) not in cands  # -2/9 < -1/5: outside the allowed interval


def _monic(design):
    """p_c and p_o from the derived gains, highest power first (p_c = s^n + c_n s^(n-1) + ... + c_1, p_o = s^N + l_1 s^(N-1) + ...)."""
    return [list(reversed(design.c)), list(design.ell)]


def _roots_scaled(coeffs, factor):
    """p(s/f)·f^N: the polynomial whose roots are f times p's, coefficient k times f^k (exact)."""
    return [a * factor ** (k + 1) for k, a in enumerate(coeffs)]


@pytest.mark.parametrize(
    "controller, observer",
    [
        ({"gains": [120, 3600]}, {"gains": [600, 144000, 17280000, 1036800000, 24883200000]}),
        ({"poles": ["-30+40j", "-30-40j"]}, {"poles": [-100, -110, -120, -130, -140]}),
        ({"poles": {"bandwidth": 60, "damping": 1}}, {"poles": {"bandwidth": 120, "damping": "0.8", "kappa": 90}}),
    ],
)
def test_scaling_a_polynomial_scales_its_roots(controller, observer):
    base = tomllib.loads(EXAMPLE.read_text())
    base["controller"] = {"rho": "7/10", **controller}
    base["observer"] = {"iota": "-2/15", **observer}
    before = _monic(derive(parse_spec(base)))
    data = copy.deepcopy(base)
    for key, value in {**scaled(base["controller"], Fraction(3, 2), "controller"), **scaled(base["observer"], Fraction(1, 4), "observer")}.items():
        put(data, key, value)
    after = _monic(derive(parse_spec(data)))
    assert after == [_roots_scaled(before[0], Fraction(3, 2)), _roots_scaled(before[1], Fraction(1, 4))]


def test_toml_writer_round_trips_the_example_and_awkward_strings():
    data = tomllib.loads(EXAMPLE.read_text())
    assert tomllib.loads(dumps(data)) == data
    odd = {"name": 'a "quoted"\\ name\twith\ncontrol \x01', "t": {"k": [1, 2.5, True, {"x": "y"}], "inline": {"a": 1}}}
    assert tomllib.loads(dumps(odd, {"t.k": "a note"}, header="line one\nline two")) == odd


def _row(point: int, k: int, peak: float, rough: float, stable: bool) -> dict[str, object]:
    return {
        "point": point,
        "realisation": k,
        "seed": k,
        "stable": stable,
        "diverged": False,
        "peak_error": peak,
        "roughness": rough,
        "band_width": peak,
        "rms_error": peak / 2,
        "max_abs_u": 1.0,
        "certified": True,
        "samples": 10,
        "seconds": 0.0,
    }


def _fake_tuner(score, settings):
    """A tuner whose runs are a function of the candidate's spec: no simulation."""
    base = tomllib.loads(EXAMPLE.read_text())

    def evaluate(work):
        by_index = {p.index: p for p in work.points}
        return [_row(i, k, *score(by_index[i].spec, by_index[i].gain_factor)) for i, ks in work.pending.items() for k in ks]

    return Tuner(base, {}, settings, evaluate)


def test_the_tuner_never_recommends_worse_than_the_original_or_the_baseline():
    settings = TuneSettings(budget=12, realisations=4, max_roughness=None, gain_interval=(Fraction(85, 100), Fraction(12, 10)), seed=1)

    def everything_else_worse(spec, f):
        linear = spec.observer.iota == 0 and spec.controller.rho == 1
        original = spec.observer.iota == Fraction(-2, 15) and spec.controller.rho == Fraction(7, 10)
        return (0.05 if linear else 0.01 if original else 0.5), 0.1, True

    result = _fake_tuner(everything_else_worse, settings).run()
    assert result.fell_back and result.chosen is result.original

    def iota_near_zero_wins(spec, f):
        return 0.01 + abs(float(spec.observer.iota) + 0.04), 0.1, True

    result = _fake_tuner(iota_near_zero_wins, settings).run()
    assert not result.fell_back and result.chosen.median("peak_error") < result.original.median("peak_error")
    assert len(result.candidates) == 12


def test_roughness_cap_and_gain_interval_are_constraints():
    settings = TuneSettings(budget=10, realisations=2, max_roughness=0.2, gain_interval=(Fraction(85, 100), Fraction(12, 10)), seed=2)

    def rough_when_rho_small(spec, f):
        rough = 0.5 if spec.controller.rho < Fraction(9, 10) else 0.1
        finite_time_observer = 0.005 if spec.observer.iota != 0 else 0.0
        return 0.01 + float(spec.controller.rho) / 100 - finite_time_observer, rough, True  # smaller rho: smaller error, rougher

    result = _fake_tuner(rough_when_rho_small, settings).run()
    assert not result.fell_back and result.chosen.median("roughness") <= 0.2
    assert any(c.median("peak_error") < result.chosen.median("peak_error") for c in result.candidates)  # the cap cost something

    def fragile_unless_linear_observer(spec, f):
        nonlinear = spec.observer.iota != 0
        return (0.001 if nonlinear else 0.04), 0.1, f == 1 or not nonlinear

    result = _fake_tuner(fragile_unless_linear_observer, settings).run()
    assert any(c.finalist and c.bounded_over_gain is False for c in result.candidates)
    # the nonlinear observers win at f = 1 but are not bounded at both f: a linear observer is recommended
    assert result.chosen.bounded_over_gain is True and result.chosen.point.spec.observer.iota == 0


@pytest.mark.slow
def test_a_small_tune_on_a_coarse_encoder_beats_the_bundled_design(tmp_path):
    text = EXAMPLE.read_text().replace("duration = 6 ", 'duration = "2.5" ')
    spec = tmp_path / "short.toml"
    spec.write_text(text)
    out = tmp_path / "tune"
    assert main(["tune", str(spec), "--sensor", "encoder:12", "--budget", "6", "--realisations", "2", "--workers", "2", "--seed", "4", "-o", str(out)]) == 0
    doc = json.loads((out / "tune.json").read_text())
    chosen = next(c for c in doc["candidates"] if c["index"] == doc["chosen"])
    original = next(c for c in doc["candidates"] if c["origin"] == "original")
    baseline = next(c for c in doc["candidates"] if c["origin"] == "baseline")
    assert chosen["peak_error"]["median"] < original["peak_error"]["median"]
    assert chosen["peak_error"]["median"] <= min(original["peak_error"]["median"], baseline["peak_error"]["median"])
    tuned = load_spec(out / "tuned.toml")  # a valid spec, certified
    assert derive(tuned).certified and tuned.rig.sensor.bits == 12
    for key, value in chosen["overrides"].items():  # it holds what the tune chose
        node = tomllib.loads((out / "tuned.toml").read_text())
        for part in key.split("."):
            node = node[part]
        assert node == value
    assert parse_spec(tomllib.loads((out / "tuned.toml").read_text())).observer.iota == tuned.observer.iota
    assert math.isfinite(chosen["roughness"]["median"])
    for name in ("tune.md", "tune.html", "runs.csv", "figures/tune_pareto.png"):
        assert (out / name).is_file()


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--sensor", "encoder"], "--sensor"),
        (["--sensor", "encoder:1"], "--sensor"),
        (["--sensor", "noise:-1"], "--sensor"),
        (["--sensor", "encoder:12", "--budget", "2"], "--budget"),
        (["--sensor", "encoder:12", "--gain-interval", "1.1:2"], "--gain-interval"),
    ],
)
def test_bad_tune_input_exits_2_and_writes_nothing(tmp_path, capsys, extra, field):
    out = tmp_path / "t"
    assert main(["tune", str(EXAMPLE), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rftc tune: {field}")
    assert not out.exists()


@pytest.mark.parametrize("command", ["tune", "sweep"])
@pytest.mark.parametrize("workers", ["0", "-3"])
def test_workers_below_one_exit_2_before_any_cluster_starts(tmp_path, capsys, monkeypatch, command, workers):
    import rftc.sweep

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    # `workers or default_workers()` would take 0 for "every core": the check must come first
    monkeypatch.setattr(rftc.sweep, "dask_client", no_cluster)
    out = tmp_path / "t"
    extra = ["--sensor", "encoder:12", "--budget", "3", "--realisations", "1"] if command == "tune" else []
    assert main([command, str(EXAMPLE), "--workers", workers, "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rftc {command}: --workers"), err
    assert not out.exists()
