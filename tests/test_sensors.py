"""Sensor models: parsing, the readings by hand, reproducibility, and the CasADi reference
and the C loop reading the same numbers at every sample (encoder + offset, noise, delay)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.errors import SpecError
from rftc.designer.rigs.sensors import IDEAL, EncoderSensor, IdealSensor, NoiseSensor
from rftc.designer.spec.model import parse_spec
from rftc.verification.experiments import experiment_signals, paper_experiment, rig_plant, with_sensor
from rftc.verification.harness.build import build_library
from rftc.verification.harness.loop import c_closed_loop, c_measure
from rftc.verification.plants.manipulator import manipulator_plant
from rftc.verification.plants.sensors import noise_sequence
from rftc.verification.reference.law import ReferenceController
from rftc.verification.reference.loop import simulate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper-manipulator.toml"


def _spec(sensor: dict[str, object], duration: str = "6"):
    doc = tomllib.loads(EXAMPLE.read_text())
    doc["rig"]["sensor"] = sensor
    doc["rig"]["duration"] = duration
    return parse_spec(doc)


def test_sensor_keys_parse_into_the_models():
    assert _spec({"kind": "ideal"}).rig.sensor == IDEAL
    assert _spec({"kind": "ideal", "delay": 3}).rig.sensor == IdealSensor(3)
    enc = _spec({"kind": "encoder", "bits": 14, "offset": "0.25", "sigma": "1e-5", "seed": 9, "delay": 1}).rig.sensor
    assert enc == EncoderSensor(14, Fraction(1, 4), Fraction(1, 100000), 9, 1)
    assert _spec({"kind": "noise", "sigma": "1e-4"}).rig.sensor == NoiseSensor(Fraction(1, 10000))


@pytest.mark.parametrize(
    "sensor, field",
    [
        ({"kind": "encoder", "bits": 14, "offset": 1}, "rig.sensor.offset"),
        ({"kind": "encoder", "bits": 14, "offset": "-0.1"}, "rig.sensor.offset"),
        ({"kind": "noise", "sigma": 0}, "rig.sensor.sigma"),
        ({"kind": "noise"}, "rig.sensor.sigma"),
        ({"kind": "noise", "sigma": "1e-4", "seed": -1}, "rig.sensor.seed"),
        ({"kind": "noise", "sigma": "1e-4", "seed": 1.5}, "rig.sensor.seed"),
        ({"kind": "ideal", "delay": -1}, "rig.sensor.delay"),
        ({"kind": "ideal", "delay": 5000}, "rig.sensor.delay"),
        ({"kind": "ideal", "sigma": "1e-4"}, "rig.sensor"),
    ],
)
def test_bad_sensor_keys_name_the_field(sensor, field):
    with pytest.raises(SpecError) as err:
        _spec(sensor)
    assert str(err.value).startswith(field)


def _reading(sensor, q: float, nu: float = 0.0) -> float:
    spec = _spec({"kind": "ideal"})
    plant = manipulator_plant(dataclasses.replace(spec.rig, sensor=sensor), 1 / spec.psi0, spec.ts)
    return plant.output(np.array([q, 0.0]), nu)


def test_encoder_with_offset_reads_the_nearest_count_of_shifted_edges():
    delta = 2 * math.pi / 2**10
    # offset o: count edges at (j + 1/2 - o)·Δ, reading Δ·(⌊q/Δ + 1/2 + o⌋ − o) (worked by hand)
    enc = EncoderSensor(10, Fraction(1, 4))
    assert _reading(enc, 0.0) == pytest.approx(-0.25 * delta, rel=1e-12)  # ⌊0.75⌋ = 0
    assert _reading(enc, 0.3 * delta) == pytest.approx(0.75 * delta, rel=1e-12)  # ⌊1.05⌋ = 1
    assert _reading(enc, 0.2 * delta) == pytest.approx(-0.25 * delta, rel=1e-12)  # ⌊0.95⌋ = 0
    assert _reading(enc, -0.8 * delta) == pytest.approx(-1.25 * delta, rel=1e-12)  # ⌊-0.05⌋ = -1
    for q in np.linspace(-0.3, 0.3, 97):
        assert abs(_reading(enc, q) - q) <= delta / 2 * (1 + 1e-12)  # unbiased: within half a count
    # noise enters before the encoder: σ·ν moves q across an edge
    noisy = EncoderSensor(10, Fraction(0), Fraction(1, 1000))
    assert _reading(noisy, 0.45 * delta, nu=0.0) == 0.0
    assert _reading(noisy, 0.45 * delta, nu=0.1 * delta / 1e-3) == pytest.approx(delta, rel=1e-12)
    assert _reading(NoiseSensor(Fraction(1, 1000)), 0.2, nu=-1.5) == pytest.approx(0.2 - 1.5e-3, rel=1e-15)


def test_noise_draws_come_from_the_seed_alone():
    a = noise_sequence(NoiseSensor(Fraction(1, 10000), seed=5), 1000)
    assert np.array_equal(a, np.random.default_rng(5).standard_normal(1000))
    assert not np.array_equal(a, noise_sequence(NoiseSensor(Fraction(1, 10000), seed=6), 1000))
    assert abs(a.mean()) < 0.1 and abs(a.std() - 1) < 0.07  # 1000 standard normal draws: 3-sigma bounds 0.095, 0.067
    assert not noise_sequence(EncoderSensor(12), 10).any() and not noise_sequence(IDEAL, 10).any()


SENSORS = [
    {"kind": "encoder", "bits": 12, "offset": "0.37", "sigma": "2e-4", "seed": 4, "delay": 2},
    {"kind": "noise", "sigma": "1e-4", "seed": 11, "delay": 1},
    {"kind": "encoder", "bits": 14, "offset": "0.8"},
]


@pytest.fixture(scope="module", params=range(len(SENSORS)), ids=["encoder+noise+delay", "noise+delay", "encoder+offset"])
def case(request, tmp_path_factory):
    spec = _spec(SENSORS[request.param], duration="0.5")
    design = derive(spec)
    exp = paper_experiment(spec, 1)
    plant, signals = rig_plant(spec), experiment_signals(spec, exp)
    ref = simulate(ReferenceController.from_design(design), plant, signals)
    c_dir = tmp_path_factory.mktemp("c")
    for name, text in generate_files(design).items():
        (c_dir / name).write_text(text)
    return spec, plant, signals, ref, build_library(c_dir, design.name, plant.model)


def _near_an_edge(spec, ref, signals) -> np.ndarray:
    """Samples whose pre-quantiser value lies within 1e-9 counts of a count edge (round-off may flip those)."""
    sensor = spec.rig.sensor
    if not isinstance(sensor, EncoderSensor):
        return np.zeros(ref.y.size, dtype=bool)
    delta = sensor.quantum(spec.rig.encoder_span)
    v = ref.output + float(sensor.sigma or 0) * signals.nu
    frac = (v / delta + 0.5 + float(sensor.offset)) % 1.0
    near = np.minimum(frac, 1 - frac) < 1e-9
    d = sensor.delay
    return np.concatenate([np.repeat(near[:1], d), near[: near.size - d]]) if d else near


def test_c_sensor_reads_the_references_states_as_the_reference_does(case):
    spec, plant, signals, ref, lib = case
    y_c = c_measure(lib, plant, ref.x, signals.nu)
    near = _near_an_edge(spec, ref, signals)
    assert near.sum() == 0 or near.sum() < 3
    scale = np.abs(ref.y).max()
    assert np.abs(y_c - ref.y)[~near].max() <= 1e-15 * scale  # the same expression, compiled: round-off at most


def test_c_loop_and_reference_read_the_same_until_a_count_edge_parts_them(case):
    spec, plant, signals, ref, lib = case
    loop = c_closed_loop(lib, plant, signals)
    # the loops are chaotic with a quantiser; the first 200 samples (20 ms) agree to round-off
    assert np.abs(loop.y[:200] - ref.y[:200]).max() <= 1e-12 * np.abs(ref.y[:200]).max()
    assert np.abs(loop.output[:200] - ref.output[:200]).max() <= 1e-9


def test_a_run_is_reproducible_from_its_parameters(case):
    spec, plant, signals, ref, lib = case
    again = c_closed_loop(lib, rig_plant(spec), experiment_signals(spec, paper_experiment(spec, 1)))
    first = c_closed_loop(lib, plant, signals)
    assert np.array_equal(again.y, first.y) and np.array_equal(again.u, first.u)


def test_delay_shifts_the_readings_by_whole_samples():
    base = _spec({"kind": "noise", "sigma": "1e-4", "seed": 2}, duration="0.05")
    design = derive(base)
    readings = {}
    for d in (0, 3):
        spec = with_sensor(base, NoiseSensor(Fraction(1, 10000), seed=2, delay=d))
        plant, signals = rig_plant(spec), experiment_signals(spec, paper_experiment(spec, 1))
        traj = simulate(ReferenceController.from_design(design), plant, signals)
        # the measurements m_k = q_k + σ·ν_k of this run, by hand; the loop read m_{max(k-d, 0)}
        m = traj.output + 1e-4 * signals.nu
        expected = np.concatenate([np.repeat(m[:1], d), m[: m.size - d]]) if d else m
        assert np.abs(traj.y - expected).max() <= 1e-15 * np.abs(m).max() + 1e-18
        readings[d] = traj.y
    assert not np.array_equal(readings[0], readings[3])
