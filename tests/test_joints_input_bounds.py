"""Multi-joint inputs that escaped the bad-input rule (exit 2, one line, nothing written):
an M0 whose inverse a double cannot hold, and command-line options a multi-joint command
used to ignore without a word."""

from __future__ import annotations

import tomllib
from fractions import Fraction
from pathlib import Path

import pytest
import tomli_w
from joint_docs import doc
from spec_docs import example_doc

from rftc.cli import main

ARM_EXAMPLE = "examples/two-link-arm.toml"


def _bad(argv: list[str], capsys, command: str) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and captured.err.startswith(f"rftc {command}: "), captured.err
    assert "Traceback" not in captured.err and "internal error" not in captured.err
    return captured.err


def _near_singular(tmp_path):
    # det = (2e-300)^2 - (2e-300 - 1e-320)^2 ≈ 4e-620: the exact inverse has entries of
    # about 2e-300 / 4e-620 = 5e319, past the largest double (1.8e308), so no C can hold it
    off = "1.99999999999999999999e-300"
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(doc(plant={"order": 2, "joints": 2, "inertia": [["2e-300", off], [off, "2e-300"]]})))
    return path


def test_m0_whose_inverse_overflows_a_double_is_exit_2(tmp_path, capsys):
    path = _near_singular(tmp_path)
    assert "plant.inertia" in _bad(["design", str(path)], capsys, "design")
    out = tmp_path / "out"
    assert "plant.inertia" in _bad(["generate", str(path), "-o", str(out)], capsys, "generate")
    assert not out.exists()


def test_a_near_singular_m0_a_double_can_invert_still_designs(tmp_path, capsys):
    # the inverse of [[1, a], [a, 1]] with 1 - a = 1e-21 has entries about 5e20: fine in a double
    a = "0.999999999999999999999"
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(doc(plant={"order": 2, "joints": 2, "inertia": [[1, a], [a, 1]]})))
    assert main(["generate", str(path), "-o", str(tmp_path / "out")]) == 0


def test_verify_set_on_a_multi_joint_spec_is_exit_2(capsys):
    # a multi-joint design takes no codegen.tunable: a --set used to be dropped silently
    # (verify ran the untuned C and passed, exit 0)
    err = _bad(["verify", ARM_EXAMPLE, "--set", "observer.bandwidth=130"], capsys, "verify")
    assert "--set" in err
    assert "--set" in _bad(["verify", ARM_EXAMPLE, "--set", "observer.bandwidth="], capsys, "verify")


@pytest.mark.slow
def test_bad_build_options_on_a_multi_joint_spec_are_exit_2(tmp_path, capsys):
    # the multi-joint report has no period study: the option used to be ignored; a
    # realisation count must be a whole number >= 0 (-1 used to be ignored too); nothing written
    out = tmp_path / "out"
    for command, extra in (("build", ["--sensor-realisations", "-1"]), ("build", ["--period-study"])):
        err = _bad([command, ARM_EXAMPLE, "-o", str(out), *extra], capsys, command)
        assert extra[0] in err
        assert not out.exists()
    for text in ("2.5", "x", ""):  # not an integer: argparse's error, one line, exit 2
        with pytest.raises(SystemExit) as stop:
            main(["report", ARM_EXAMPLE, "-o", str(out), "--sensor-realisations", text])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rftc report: argument --sensor-realisations: invalid int value"), err
        assert not out.exists()


def test_a_literal_past_a_double_is_a_spec_error_not_an_overflow():
    # the message used to print float(value), which raises for a Fraction past 1.8e308
    from rftc.designer.errors import SpecError
    from rftc.designer.targets.c99.printer import SCALARS

    with pytest.raises(SpecError, match=r"got about 1e(399|400)$"):
        SCALARS["double"].literal(Fraction(10) ** 400)


@pytest.mark.slow
def test_verify_set_a_float_build_cannot_hold_is_exit_2(tmp_path, capsys):
    # ω_o = 1e20 gives l_5 = 1e100 > FLT_MAX: the C's set function refuses it (code 2);
    # that used to be exit 1, a failed check, though the input is what cannot be built
    data = example_doc()
    data["codegen"] = {"scalar": "float", "tunable": ["observer.bandwidth"]}
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    err = _bad(["verify", str(path), "--set", "observer.bandwidth=1e20"], capsys, "verify")
    assert "--set" in err and "float" in err


def _arm(tmp_path, sampling_period: str | None = None, duration: str | None = None):
    data = tomllib.loads(Path(ARM_EXAMPLE).read_text())
    if sampling_period is not None:
        data["sampling"]["period"] = sampling_period
    if duration is not None:
        data["rig"]["duration"] = duration
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.mark.parametrize(
    ("period", "duration", "field"),
    [
        ("1e-300", None, "rig.duration"),  # 6e300 samples: was exit 3, numpy's maximum size
        ("1", None, "rig.duration"),  # 0.3 s at 1 s: no sample; was exit 3, an IndexError
        ("0.2", None, "rig.duration"),  # 30 samples of the 6 s run: verify compared 3 and passed
        ("0.01", "1000", "sampling.period"),  # the run is long enough; the 0.3 s closed loop has 30 samples
    ],
)
def test_multi_joint_verify_refuses_runs_without_enough_or_with_too_many_samples(tmp_path, capsys, period, duration, field):
    err = _bad(["verify", str(_arm(tmp_path, period, duration))], capsys, "verify")
    assert f": {field}: " in err


@pytest.mark.parametrize("duration", ["1e300", "1e-5"])
def test_multi_joint_build_refuses_a_bad_duration_before_its_first_step(tmp_path, capsys, duration):
    # was exit 3 after the first progress line (numpy's maximum size; an IndexError)
    out = tmp_path / "out"
    assert "rig.duration" in _bad(["build", str(_arm(tmp_path, duration=duration)), "-o", str(out)], capsys, "build")
    assert not out.exists()


@pytest.mark.parametrize(("key", "value"), [("duration", "1e300"), ("period", "1e-300")])
def test_single_joint_verify_refuses_a_run_of_too_many_samples(tmp_path, capsys, key, value):
    # 6e300 samples: was exit 3 (numpy's maximum size), or a MemoryError for fewer
    data = example_doc()
    (data["rig"] if key == "duration" else data["sampling"])[key] = value
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    assert "rig.duration: must be at most 10000000 sampling periods" in _bad(["verify", str(path)], capsys, "verify")


def test_a_reference_past_nyquist_is_exit_2_for_one_joint(tmp_path, capsys):
    # 1e300 Hz: its derivatives A·ω^i overflowed, exit 3
    data = example_doc()
    data["rig"]["reference"]["frequency"] = "1e300"
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    assert "rig.reference.frequency: must be below the Nyquist" in _bad(["verify", str(path)], capsys, "verify")


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("reference", {"amplitude_deg": 5, "frequency": "1e300"}, "rig.joints[1].reference.frequency"),  # was exit 3
        ("disturbance", [{"amplitude": 1, "frequency": 6000}], "rig.joints[1].disturbance[0].frequency"),  # 6 kHz > 5 kHz: was run, exit 0
    ],
)
def test_multi_joint_sinusoids_past_nyquist_are_exit_2(tmp_path, capsys, key, value, field):
    data = tomllib.loads(Path(ARM_EXAMPLE).read_text())
    data["rig"]["joints"][1][key] = value
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    assert f"{field}: must be below the Nyquist" in _bad(["verify", str(path)], capsys, "verify")


def test_verify_set_with_a_c_dir_that_is_not_a_tunable_build_names_the_missing_function(tmp_path, capsys):
    # the driver calls paper_set_observer_bandwidth, which that C lacks: was exit 3, an
    # OSError from ctypes ("undefined symbol"); now the link fails, a check (exit 1)
    c_dir = tmp_path / "c"
    assert main(["generate", "examples/paper-manipulator.toml", "-o", str(c_dir)]) == 0
    data = example_doc()
    data["codegen"] = {"tunable": ["observer.bandwidth"]}
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    capsys.readouterr()
    assert main(["verify", str(path), "--c-dir", str(c_dir), "--set", "observer.bandwidth=130"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "undefined reference to `paper_set_observer_bandwidth'" in err, err


def test_an_override_of_a_joint_that_does_not_exist_lists_the_joints_that_do(tmp_path, capsys):
    # "joint.2: is not a known key (known here: none)" told the user nothing
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(doc(joint={"2": {"controller": {"rho": "1/2"}}})))
    assert "joint.2: is not a known key (known here: 0, 1)" in _bad(["design", str(path)], capsys, "design")


@pytest.mark.parametrize(
    "changes",
    [
        {"observer": {"iota": "-2/15", "poles": {"bandwidth": 120}, "innovation_limit": "0.1"}},
        {"joint": {"1": {"observer": {"innovation_limit": "0.1", "max_rejects": 3}}}},
    ],
    ids=["shared", "joint 1"],
)
def test_an_innovation_limit_reaches_the_multi_joint_c(tmp_path, changes):
    # once refused (exit 2: the multi-joint C had no fault 3); now the C rejects outliers
    # of each joint with a limit (tests/test_joints_outliers.py)
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(doc(**changes)))
    out = tmp_path / "out"
    assert main(["generate", str(path), "-o", str(out)]) == 0
    text = (out / "arm.c").read_text()
    assert "ARM_J1_INNOVATION_LIMIT_" in text and ("ARM_J0_INNOVATION_LIMIT_" in text) == ("observer" in changes)
