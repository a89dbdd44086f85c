"""rftc sweep's plan: --vary/--set parsing, points, and bad input (exit 2, nothing written)."""

from __future__ import annotations

import tomllib
from fractions import Fraction

import pytest

from rftc.cli import main
from rftc.designer.errors import SpecError
from rftc.designer.rigs.sensors import EncoderSensor
from rftc.sweeps.plan import build_point, parse_set, parse_vary, point_overrides


def test_lists_grids_and_draws():
    assert parse_vary("rig.sensor.bits=12,14,16").values == (12, 14, 16)
    assert parse_vary("observer.iota=-2/15,-2/25").values == ("-2/15", "-2/25")
    # lin:0:1:5 is 0, 1/4, 1/2, 3/4, 1 (by hand); exact, as fractions
    assert parse_vary("x.y=lin:0:1:5").values == (0, "1/4", "1/2", "3/4", 1)
    logs = [float(v) for v in parse_vary("x.y=log:1e-5:1e-3:3").values]
    assert logs == pytest.approx([1e-5, 1e-4, 1e-3], rel=1e-12)
    joined = parse_vary("observer.poles.bandwidth+observer.poles.kappa=60,90")
    assert joined.keys == ("observer.poles.bandwidth", "observer.poles.kappa")
    draw = parse_vary("rig.inertia_ratio=uniform:0.5:1.5")
    assert draw.random and draw.low == Fraction(1, 2)
    assert parse_set("rig.sensor.kind=encoder") == ("rig.sensor.kind", "encoder")


@pytest.mark.parametrize("text", ["noequals", "Bad.Key=1", "a..b=1", "a=", "a=1,,2", "a=lin:0:1", "a=log:0:1:3", "a=uniform:2:1", "a=int:1.5:3", "a+a=1"])
def test_bad_vary_is_a_spec_error(text):
    with pytest.raises(SpecError):
        parse_vary(text)


def test_points_cross_the_grid_with_the_draws_reproducibly():
    axes = [parse_vary("a.b=1,2,3"), parse_vary("c=uniform:0:1")]
    points = point_overrides(axes, samples=2, seed=7)
    assert len(points) == 6 and [p["a.b"] for p in points] == [1, 1, 2, 2, 3, 3]
    # the same two draws under every grid value, and the same again for the same seed
    assert [p["c"] for p in points[:2]] == [p["c"] for p in points[4:]]
    assert point_overrides(axes, samples=2, seed=7) == points
    assert point_overrides(axes, samples=2, seed=8) != points
    with pytest.raises(SpecError, match="--samples"):
        point_overrides([parse_vary("a.b=1")], samples=3, seed=0)


def test_point_specs_carry_the_override_and_the_variant(example_path):
    base = tomllib.loads(example_path.read_text())
    point = build_point(0, base, {"observer.iota": "-2/25", "rig.sensor.kind": "encoder", "rig.sensor.bits": 14})
    assert point.spec.observer.iota == Fraction(-2, 25)
    assert point.spec.rig.sensor == EncoderSensor(14)
    assert base["observer"]["iota"] == "-2/15"  # the base data is not touched
    baseline = build_point(1, base, {"variant": "baseline"}).spec
    assert baseline.observer.iota == 0 and baseline.controller.rho == 1
    lin_obs = build_point(2, base, {"variant": "linear_observer", "gain_factor": "0.9"})
    assert lin_obs.spec.observer.iota == 0 and lin_obs.spec.controller.rho == Fraction(7, 10) and lin_obs.gain_factor == Fraction(9, 10)
    with pytest.raises(SpecError, match=r"^observer.iota: must"):
        build_point(3, base, {"observer.iota": "-1/4"})
    with pytest.raises(SpecError, match="is not a table"):
        build_point(4, base, {"observer.iota.x": 1})


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--vary", "observer.iota=-1/4"], "observer.iota"),
        (["--vary", "rig.sensor.bits=14"], "rig.sensor"),  # bits needs kind = encoder: the spec parser says so
        (["--vary", "nonsense"], "--vary"),
        (["--realisations", "0"], "--realisations"),
        (["--vary", "variant=bogus"], "variant"),
    ],
)
def test_bad_sweep_input_exits_2_and_writes_nothing(example_path, tmp_path, capsys, extra, field):
    out = tmp_path / "sweep"
    assert main(["sweep", str(example_path), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rftc sweep: {field}")
    assert not out.exists()


def test_a_folder_with_another_sweep_is_refused(example_path, tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "runs.csv").write_text("mine\n")
    assert main(["sweep", str(example_path), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "runs.csv").read_text() == "mine\n"
    assert main(["sweep", str(example_path), "-o", str(tmp_path / "none"), "--resume"]) == 2
    assert "no sweep.json" in capsys.readouterr().err
