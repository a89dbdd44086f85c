"""The plant-kind and sensor registries: both layers agree on the names, bad kinds are
exit 2, the chain's model matches hand-derived values and an independent integrator,
and each kind's rules stay its own."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from spec_docs import example_doc, minimal_doc, write

from rftc import SpecError, derive, parse_spec
from rftc.cli import main
from rftc.designer.rigs.chain import ChainRig
from rftc.designer.rigs.fields import Load, Sinusoid
from rftc.designer.rigs.registry import DEFAULT_KIND, RIG_KINDS
from rftc.designer.rigs.sensors import SENSOR_KINDS, EncoderSensor
from rftc.verification.experiments import paper_experiment, rig_plant
from rftc.verification.plants.chain import chain_plant
from rftc.verification.plants.kinds import PLANT_KINDS, plant_kind
from rftc.verification.plants.model import linearise, plant_functions, rhs_function
from rftc.verification.plants.sensors import SENSOR_MODELS


def test_designer_and_verification_registries_name_the_same_kinds():
    assert set(RIG_KINDS) == set(PLANT_KINDS) and DEFAULT_KIND in RIG_KINDS
    assert all(kind.key == key for key, kind in PLANT_KINDS.items())
    assert set(SENSOR_KINDS) == set(SENSOR_MODELS)


def test_unknown_rig_kind_is_exit_2_naming_rig_kind(tmp_path, capsys):
    doc = example_doc()
    doc["rig"]["kind"] = "hexapod"
    assert main(["design", str(write(doc, tmp_path / "s.toml"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rig.kind: must be one of manipulator, chain" in err and "hexapod" in err


def test_a_spec_without_a_rig_gets_the_chain_with_its_defaults():
    spec = parse_spec(minimal_doc(3, 2))
    assert spec.rig == parse_spec(_chain_doc(3, 2)).rig and plant_kind(spec).key == "chain"


def test_the_bundled_example_reads_as_a_manipulator_without_a_kind():
    doc = example_doc()
    assert "kind" not in doc["rig"]
    assert parse_spec(doc).rig.kind == "manipulator"
    doc["rig"]["kind"] = "manipulator"
    assert parse_spec(doc).rig == parse_spec(example_doc()).rig


def _chain_doc(n: int = 3, m: int = 2, **rig) -> dict:
    doc = minimal_doc(n, m)
    doc["rig"] = {"kind": "chain", **rig}
    return doc


def test_chain_rig_defaults_and_its_own_keys():
    rig = parse_spec(_chain_doc(3, 2)).rig
    assert isinstance(rig, ChainRig)
    assert rig.polynomial == (1, Fraction(-4, 5)) and rig.disturbance == () and rig.input_gain_ratio == Fraction(5, 4)
    assert (rig.reference.amplitude, rig.reference.frequency, rig.duration) == (Fraction(1, 2), 1, 4)
    assert rig.load == Load(1, Fraction(5, 2), Fraction(7, 2))  # a step of 1 on [5/8, 7/8) of 4 s
    short = parse_spec(_chain_doc(3, 2, duration=2)).rig
    assert (short.load.start, short.load.stop) == (Fraction(5, 4), Fraction(7, 4))
    assert parse_spec(_chain_doc(load={"value": 0, "start": 1, "stop": 2})).rig.load is None
    assert parse_spec(_chain_doc(load={"value": "-0.5", "start": 1, "stop": 2})).rig.load == Load(Fraction(-1, 2), 1, 2)
    with pytest.raises(SpecError, match=r"^rig\.load\.stop: must be later than rig\.load\.start"):
        parse_spec(_chain_doc(load={"value": 1, "start": 2, "stop": 1}))
    with pytest.raises(SpecError, match=r"^rig\.link_mass: is not a known key"):
        parse_spec(_chain_doc(link_mass=1))  # a manipulator key means nothing to the chain
    with pytest.raises(SpecError, match=r"^rig\.disturbance\.sinusoids\[0\]\.frequency: must be >= 0"):
        parse_spec(_chain_doc(disturbance={"sinusoids": [{"amplitude": 1, "frequency": -1}]}))
    with pytest.raises(SpecError, match=r"^rig\.input_gain_ratio: must not be zero"):
        parse_spec(_chain_doc(input_gain_ratio=0))


def test_chain_rhs_against_a_hand_derived_value():
    """x''' = ψ·u + load + 1 − 0.8t + 0.3t² + 0.5·sin(2π·2t + 0.1), by hand at one point."""
    wave = Sinusoid(Fraction(1, 2), Fraction(2), Fraction(1, 10))
    plant = chain_plant(3, 1e-3, 2.0, (1.0, -0.8, 0.3), sinusoids=(wave,))
    x, u, t, load = [0.1, -0.2, 0.3], 0.4, 0.7, 0.05
    got = np.asarray(rhs_function(plant.model)(x, u, t, load, np.asarray(plant.params))).ravel()
    xi = 1 - 0.8 * 0.7 + 0.3 * 0.49 + 0.5 * math.sin(2 * math.pi * 2 * 0.7 + 0.1)
    assert got == pytest.approx([-0.2, 0.3, 2 * 0.4 + 0.05 + xi], rel=1e-15)


def test_chain_step_with_sinusoids_matches_an_independent_integrator():
    """The sinusoids' Taylor series per step against scipy's DOP853 on the rhs written by hand."""
    waves = (Sinusoid(Fraction(1, 2), Fraction(3), Fraction(1, 5)), Sinusoid(Fraction(-2), Fraction(40), Fraction(0)))
    ts = 1e-3
    plant = chain_plant(2, ts, 3.0, (0.5, 0.1), (0.2, -0.1), waves)
    u, t0 = 0.25, 0.3

    def rhs(t, x):
        xi = 0.5 + 0.1 * t + 0.5 * math.sin(2 * math.pi * 3 * t + 0.2) - 2 * math.sin(2 * math.pi * 40 * t)
        return [x[1], 3.0 * u + xi]

    step = plant_functions(plant.model)[0]
    x = np.array(plant.x0)
    for k in range(20):
        x = np.asarray(step(x, u, t0 + k * ts, 0.0, np.asarray(plant.params))).ravel()
    sol = solve_ivp(rhs, (t0, t0 + 20 * ts), list(plant.x0), rtol=1e-13, atol=1e-15, method="DOP853")
    assert x == pytest.approx(sol.y[:, -1], rel=1e-11, abs=1e-14)


def test_chain_linearisation_is_the_chain_itself():
    spec = parse_spec(_chain_doc(3, 2))
    a, b, c, d = linearise(rig_plant(spec), np.zeros(3))
    assert (a == np.eye(3, k=1)).all() and (c == [[1, 0, 0]]).all() and d[0, 0] == 0
    assert b[:, 0].tolist() == [0, 0, 1.25]  # ψ_true = ratio · ψ0 with ψ0 = 1


def test_the_order_rule_belongs_to_the_manipulator():
    chain = parse_spec(_chain_doc(3, 2))
    assert plant_kind(chain).key == "chain" and paper_experiment(chain, 1).amplitude == Fraction(1, 2)
    doc = example_doc()
    doc["plant"]["order"] = 3
    doc["observer"]["poles"] = {"bandwidth": 120}
    doc["observer"]["iota"] = "-2/13"
    manipulator = parse_spec(doc)  # a valid design: the rig's rule is checked where the rig is used
    with pytest.raises(SpecError, match=r"^plant\.order: must be 2 for the manipulator rig"):
        plant_kind(manipulator)


def test_chain_sinusoid_above_nyquist_is_refused():
    doc = _chain_doc(disturbance={"sinusoids": [{"amplitude": 1, "frequency": 600}]})  # Ts = 1e-3: Nyquist 500 Hz
    with pytest.raises(SpecError, match=r"^rig\.disturbance\.sinusoids\[0\]\.frequency: must be below the Nyquist"):
        plant_kind(parse_spec(doc))


@pytest.mark.parametrize(("doc", "span"), [(example_doc(), 2 * math.pi), (_chain_doc(), 1.0)], ids=["manipulator", "chain"])
def test_the_sensor_is_the_rigs_for_every_kind(doc, span):
    """An encoder counts 2^bits per revolution of the manipulator, per unit of the chain's output."""
    doc["rig"]["sensor"] = {"kind": "encoder", "bits": 8}
    spec = parse_spec(doc)
    assert spec.rig.sensor == EncoderSensor(8)
    plant = rig_plant(spec)
    quantum = span / 256
    x = np.zeros(plant.model.nx)
    x[0] = 2.5 * quantum
    assert plant.output(x) == pytest.approx(3 * quantum)  # the nearest count, ties up
    x[0] = 0.3
    assert abs(plant.output(x) - 0.3) <= quantum / 2 and plant.true_output(x[None, :])[0] == 0.3


def test_linear_baseline_on_a_chain_of_order_3_verifies():
    """The seam carries a kind other than the manipulator, n ≠ 2, through the C checks."""
    import tempfile
    from pathlib import Path

    from rftc.designer.codegen import generate_files
    from rftc.verification.checks.verify import verify_design
    from rftc.verification.harness.files import write_tree

    design = derive(parse_spec(_chain_doc(3, 2))).baseline()
    with tempfile.TemporaryDirectory() as tmp:
        write_tree(Path(tmp), generate_files(design))
        report = verify_design(design, Path(tmp), "test", paper_experiment(design.spec, 1))
    assert report.passed, [c for c in report.checks if not c.passed]
    assert any(c.name == "closed loop max|x_C - x_ref|" for c in report.checks)


def test_write_tree_refuses_paths_outside_the_folder(tmp_path):
    from rftc.verification.harness.files import write_tree

    assert write_tree(tmp_path / "a", {"b/c.txt": "é\n", "d.bin": b"\x00"}) == [tmp_path / "a/b/c.txt", tmp_path / "a/d.bin"]
    assert (tmp_path / "a/b/c.txt").read_bytes() == "é\n".encode()
    for bad in ("../x", "/etc/x", ""):
        with pytest.raises(ValueError):
            write_tree(tmp_path / "a", {bad: "x"})
