"""``rftc sweep --resume`` checks what it resumes (issue 27, item 4), and the sweep's budgets
are bounded (item 6): a runs.csv from another plan, with a row twice, a realisation or a
point out of range, swept values or a seed not the plan's, or damaged (not UTF-8, a NUL,
a non-integer point, a short row, a field over 128 KiB, a folder, a device, a FIFO), or a
sweep.json that is a list or null, is exit 2 naming the first bad line, before anything
runs, and leaves runs.csv as it was. Before, the first kind resumed with "0 to do" and
reported another plan's numbers (exit 0), the second was exit 3 (the FIFO hung)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from conftest import EXAMPLE

from rftc.cli import main

BASE = ["--set", "rig.sensor.kind=encoder", "--set", "rig.duration=1", "--realisations", "2", "--workers", "1"]


def _args(out: Path, bits: str = "12,14", *extra: str) -> list[str]:
    return ["sweep", str(EXAMPLE), "--vary", f"rig.sensor.bits={bits}", *BASE, *extra, "-o", str(out)]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished sweep over 2 points × 2 realisations (the only Dask run of this file)."""
    out = tmp_path_factory.mktemp("sweep") / "done"
    assert main(_args(out)) == 0
    return out


@pytest.fixture
def copy(finished, tmp_path):
    out = tmp_path / "resume"
    shutil.copytree(finished, out)
    return out


def _lines(out: Path) -> list[str]:
    return (out / "runs.csv").read_text().splitlines(keepends=True)


def _resume_refused(out: Path, capsys, words: str, bits: str = "12,14") -> None:
    before = (out / "runs.csv").read_bytes() if (out / "runs.csv").is_file() else None
    assert main(_args(out, bits, "--resume")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    if before is not None:
        assert (out / "runs.csv").read_bytes() == before  # nothing already written is lost


def test_a_complete_sweep_resumes_with_nothing_to_do(copy, capsys):
    assert main(_args(copy, "12,14", "--resume")) == 0
    assert "0 to do" in capsys.readouterr().err


def test_the_runs_of_another_plan_are_refused(copy, capsys):
    # the runs over bits 12, 14 under a plan over 16, 18 (the case: the 12-bit
    # error reported as the 16-bit one)
    plan = json.loads((copy / "sweep.json").read_text())
    plan["plan"]["vary"] = ["rig.sensor.bits=16,18"]
    (copy / "sweep.json").write_text(json.dumps(plan))
    _resume_refused(copy, capsys, "line 2: rig.sensor.bits = '12', but this plan's point 0 has '16'", bits="16,18")


@pytest.mark.parametrize(
    ("damage", "words"),
    [
        (lambda ls: ls + [ls[1]], "line 6: point 0, realisation 0 is there twice"),
        (lambda ls: [ls[0], ls[1].replace("0,12,0,", "0,12,7,", 1)], "line 2: realisation 7 is not in this plan (0..1)"),
        (lambda ls: [ls[0], "9" + ls[1][1:]], "line 2: point 9 is not in this plan (0..1)"),
        (lambda ls: [ls[0], ls[1].replace("0,12,0,", "0,12,nan,", 1)], "line 2: realisation must be an integer"),
        (lambda ls: [ls[0], "x" + ls[1]], "line 2: point must be an integer"),
        (lambda ls: [ls[0], "0,12\n"], "line 2: has 2 fields, the header"),
        (lambda ls: [ls[0], "0\x00" + ls[1][1:]], "line 2: holds a NUL byte"),
        (lambda ls: [ls[0], "0," + "9" * 140_000 + "\n"], "line 2: is longer than 131072 characters"),
        (lambda ls: [ls[0], ls[1].split(",", 4)[0] + ",12,0,123," + ls[1].split(",", 4)[4]], "line 2: seed 123 is not the one --seed 0 gives"),
    ],
)
def test_a_damaged_or_foreign_row_is_refused_naming_its_line(copy, capsys, damage, words):
    (copy / "runs.csv").write_text("".join(damage(_lines(copy))))
    _resume_refused(copy, capsys, words)


def test_binary_data_is_refused(copy, capsys):
    (copy / "runs.csv").write_bytes(_lines(copy)[0].encode() + os.urandom(64) + b"\xff\xfe\n")
    _resume_refused(copy, capsys, "is not UTF-8 text")


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_a_runs_csv_that_is_not_a_file_is_refused_without_blocking(copy, capsys, kind):
    path = copy / "runs.csv"
    path.unlink()
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    assert main(_args(copy, "12,14", "--resume")) == 2
    assert "must be a regular file" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["[]", "null", '{"plan": []}', "3"])
def test_a_sweep_json_that_is_not_a_plan_is_refused(copy, capsys, text):
    (copy / "sweep.json").write_text(text)
    _resume_refused(copy, capsys, "is not a sweep plan rftc wrote")


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--seed", "-1"], "--seed: must be in 0..2^64-1"),
        (["--realisations", "1000000000"], "--realisations: must be in 1..1000000"),
        (["--realisations", "10000000"], "--realisations: must be in 1..1000000"),
        (["--realisations", "0"], "--realisations: must be in 1..1000000"),
        (["--batch", "0"], "--batch: must be in 1..1000000"),
        (["--workers", "100000"], "--workers: must be in 1..256"),
    ],
)
def test_budgets_out_of_bounds_are_exit_2_at_once(tmp_path, capsys, extra, words):
    argv = _args(tmp_path / "out")
    for i in range(0, len(extra), 2):
        at = argv.index(extra[i]) if extra[i] in argv else None
        if at is not None:
            argv[at + 1] = extra[i + 1]
        else:
            argv[-2:-2] = extra[i : i + 2]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "out").exists()


def test_points_times_realisations_are_bounded(tmp_path, capsys):
    argv = ["sweep", str(EXAMPLE), "--vary", "rig.duration=lin:1:2:1000", "--realisations", "1001", "-o", str(tmp_path / "out")]
    assert main(argv) == 2
    assert "1000 points × 1001 realisations = 1001000 runs; at most 1000000" in capsys.readouterr().err


def test_the_documented_quoted_value_is_accepted():
    from rftc.sweeps.plan import parse_vary

    assert parse_vary('observer.iota="-2/15"').values == ("-2/15",)
    assert parse_vary("observer.iota='-2/15','-2/25'").values == ("-2/15", "-2/25")
    assert parse_vary("rig.sensor.bits=12").values == (12,)
    assert parse_vary('rig.sensor.bits="12"').values == ("12",)  # quoted: a string, as TOML would hold it
