"""Defects attack round 2 (bench/attack_round.py --round 2) found, each exit 2 with one line
naming the option, within seconds, nothing written; each failed on main as stated."""

from __future__ import annotations

import time

import pytest
from conftest import ROOT

import rftc
from rftc.cli import main

PAPER = str(ROOT / "examples" / "paper-manipulator.toml")


def _bad(argv, capsys, option):
    start = time.process_time()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert option in err and "internal error" not in err
    return time.process_time() - start


def test_a_sweep_over_the_runs_bound_is_refused_before_its_points_are_parsed(tmp_path, capsys):
    # main: 60,000 listed points were each parsed as a spec (minutes) before the bound
    values = ",".join(["1"] * 60_000)
    cpu = _bad(["sweep", PAPER, "--vary", f"rig.duration={values}", "--realisations", "17", "-o", str(tmp_path / "o")], capsys, "--realisations")
    assert cpu < 30 and not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["/proc/version/x", "", "d/" * 2100])
def test_a_sweep_output_that_cannot_be_a_folder_is_exit_2(tmp_path, capsys, where):
    # main: /proc/version/x was exit 3 (NotADirectoryError), so was a 4200-character path
    # (File name too long); "" ran in the working folder, exit 0
    _bad(["sweep", PAPER, "--vary", "rig.duration=1", "-o", where], capsys, "--output")


def test_a_huge_time_limit_is_exit_2(capsys):
    # main: 1e300 overflowed the child's CPU limit and verify failed, exit 1
    _bad(["verify", PAPER, "--time-limit", "1e300"], capsys, "--time-limit")


@pytest.mark.parametrize("command", ["build", "report"])
def test_sensor_realisations_are_bounded(tmp_path, capsys, command):
    # main: 10,000,000 planned for minutes
    _bad([command, PAPER, "-o", str(tmp_path / "o"), "--sensor-realisations", "10000000"], capsys, "--sensor-realisations")
    assert not (tmp_path / "o").exists()


def test_a_c_dir_with_binary_c_is_exit_2(tmp_path, capsys):
    # main: exit 3, UnicodeDecodeError
    assert main(["generate", PAPER, "-o", str(tmp_path / "c")]) == 0
    (tmp_path / "c" / "paper.c").write_bytes(bytes(range(256)) * 20)
    _bad(["verify", PAPER, "--c-dir", str(tmp_path / "c")], capsys, "--c-dir")


def test_a_c_dir_whose_nx_disagrees_fails_verify(tmp_path, capsys):
    # main: exit 3 (replay_sync: ... must cover the same samples); now the orders row fails
    assert main(["generate", PAPER, "-o", str(tmp_path / "c")]) == 0
    header = tmp_path / "c" / "paper.h"
    header.write_text(header.read_text().replace("#define PAPER_NX 5", "#define PAPER_NX 4"))
    assert main(["verify", PAPER, "--c-dir", str(tmp_path / "c")]) == 1
    assert "C orders n, m match the design" in capsys.readouterr().out


@pytest.mark.parametrize(
    "call",
    [
        lambda: rftc.linear_baseline(PAPER, gain_factor=0),  # main: ZeroDivisionError
        lambda: rftc.linear_baseline(PAPER, gain_factor=float("nan")),
        lambda: rftc.simulate(PAPER, gain_factor=-1),  # main: ran, returned a frame
        lambda: rftc.simulate(PAPER, encoder_bits=0),  # main: ran
        lambda: rftc.simulate(PAPER, encoder_bits=10**6),  # main: OverflowError
        lambda: rftc.tune(PAPER, "out", sensor=None),  # main: AttributeError
    ],
)
def test_the_api_refuses_bad_arguments_with_a_message(call):
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    assert "must be" in str(info.value)
