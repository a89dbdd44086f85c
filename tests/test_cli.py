from __future__ import annotations

import json

from spec_docs import minimal_doc, write

from rftc.cli import main
from rftc.designer.spec.model import load_spec


def test_design_prints_the_certificate(example_path, capsys):
    assert main(["design", str(example_path)]) == 0
    out = capsys.readouterr().out
    assert "Routh first column: [1, 600, 115200, 12096000, 5308416000/7, 24883200000]" in out
    assert "rho_1 = 7/13" in out and "misprint" in out


def test_design_json_has_the_documented_fields(example_path, capsys):
    assert main(["design", str(example_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["name"] == "paper" and doc["n"] == 2 and doc["m"] == 3
    assert doc["controller"]["gains"] == ["3600", "120"]
    assert doc["controller"]["powers"] == ["7/13", "7/10"]
    assert doc["observer"]["gains"] == ["600", "144000", "17280000", "1036800000", "24883200000"]
    assert doc["observer"]["powers"] == ["13/15", "11/15", "3/5", "7/15", "1/3"]
    for part in ("controller", "observer"):
        cert = doc["hurwitz"][part]
        assert cert["hurwitz"] is True and cert["routh_first_column"][0] == "1"
    assert doc["observer"]["powers_float"][0] == 13 / 15


def test_not_hurwitz_exits_1(tmp_path, capsys):
    doc = minimal_doc()
    del doc["controller"]["poles"]
    doc["controller"]["gains"] = [-1, 2]
    assert main(["design", str(write(doc, tmp_path / "s.toml"))]) == 1
    assert "NOT Hurwitz" in capsys.readouterr().out


def test_new_writes_a_valid_spec_and_never_overwrites(tmp_path, capsys):
    path = tmp_path / "my-design.toml"
    assert main(["new", str(path)]) == 0
    spec = load_spec(path)
    assert spec.name == "my_design"
    assert main(["design", str(path)]) == 0
    path.write_text("keep me")
    assert main(["new", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err
    assert path.read_text() == "keep me"
    assert main(["new", str(path), "--force", "--name", "other"]) == 0
    assert load_spec(path).name == "other"


def test_bad_new_name_is_rejected_and_nothing_written(tmp_path, capsys):
    path = tmp_path / "x.toml"
    assert main(["new", str(path), "--name", "int"]) == 2
    assert not path.exists()
    assert capsys.readouterr().err.startswith("rftc new: --name: must not be a C keyword")


def test_new_needs_an_existing_folder(tmp_path, capsys):
    path = tmp_path / "missing" / "x.toml"
    assert main(["new", str(path)]) == 2
    assert not (tmp_path / "missing").exists()
    assert "must be in an existing folder" in capsys.readouterr().err
