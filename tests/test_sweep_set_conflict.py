"""``rftc sweep --set KEY=...`` beside ``--vary KEY=...`` (attack round 2): the swept value
silently won and the fixed one was never checked (``--set rig.duration=abc`` ran, exit 0).
Now exit 2 naming --set, before anything is written; so is a key set twice."""

from __future__ import annotations

import pytest
from conftest import ROOT

from rftc.cli import main

PAPER = str(ROOT / "examples" / "paper-manipulator.toml")


@pytest.mark.parametrize(
    ("extra", "rule"),
    [
        (["--vary", "rig.duration=1", "--set", "rig.duration=abc"], "names a key --vary sweeps"),
        (["--vary", "rig.duration=1", "--set", "rig.duration=2"], "names a key --vary sweeps"),
        (["--vary", "observer.iota=-2/15", "--set", "rig.duration=1", "--set", "rig.duration=2"], "names a key twice"),
    ],
)
def test_a_set_key_that_clashes_is_exit_2(tmp_path, capsys, extra, rule):
    out = tmp_path / "out"
    code = main(["sweep", PAPER, *extra, "-o", str(out)])
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "--set" in err and rule in err
