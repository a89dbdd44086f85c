"""``rftc build`` on the two-link example: C, verification, the experiments' goals."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cli_process import RFTC

from rftc.cli import main

pytestmark = pytest.mark.slow  # a whole build of the arm (22 s of CPU); the planted faults of the multi-joint C are test_joints_c's

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two-link-arm.toml"


def _rftc_dirs(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("rftc-"))


@pytest.fixture(scope="module")
def build_run(tmp_path_factory) -> tuple[Path, Path]:
    """One build of the example, in its own process with a TMPDIR of its own: the tests read
    its output, and the temporary-folder test sees what the whole process (its workers,
    the background compiles and their atexit handlers included) left in TMPDIR.
    (output folder, TMPDIR)"""
    out, private = tmp_path_factory.mktemp("out2"), tmp_path_factory.mktemp("tmp")
    done = subprocess.run(
        [*RFTC, "build", str(EXAMPLE), "-o", str(out)], env={**os.environ, "TMPDIR": str(private)}, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    return out, private


@pytest.fixture(scope="module")
def built(build_run) -> Path:
    return build_run[0]


def test_build_writes_the_c_the_report_and_the_figures(built):
    for name in ("report.html", "report.md", "results.json", "figures/joint0.png", "figures/joint1.png", "c/arm/arm.c", "c/arm_gpic/arm_gpic.c"):
        assert (built / name).is_file(), name
    # the C in c/arm is the golden one: the build generates what `rftc generate` does
    assert (built / "c/arm/arm.c").read_text() == (ROOT / "generated/two-link-arm/arm.c").read_text()


def test_the_c_passes_verification_against_the_reference(built):
    """The build's verification is `rftc verify`'s: every check of verify_joints_design, for
    both designs, with the replay at the reference's round-off and the closed loops together."""
    results = json.loads((built / "results.json").read_text())
    checks = results["verification"]
    assert results["passed"] and all(c["passed"] for c in checks)
    assert sorted({c["design"] for c in checks}) == ["arm", "arm_gpic"]
    by = {(c["design"], c["check"]): c for c in checks}
    for name in ("arm", "arm_gpic"):
        assert by[name, "replay tau, one sample"]["deviation"] < 1e-12
        loop = by[name, "closed loop max|q_C - q_ref|"]
        assert loop["deviation"] < loop["tolerance"]


def test_the_report_has_every_section_of_one_joints(built):
    """The arm's report is made by the single joint's code and templates: the symbolic,
    C-facts, finite-time and discussion sections are there, the finite-time claim has its figure."""
    report = (built / "report.md").read_text()
    for title in (
        "## Result: arm against its comparison arm_gpic",
        "## The finite-time claim",
        "## What the simulation reproduces, and what it does not",
        "## The design, derived exactly, joint 1",
        "## Gains as formulas (symbolic path)",
        "## The generated C",
        "## Verification: generated C against the CasADi reference",
        "## The spec",
    ):
        assert title in report, title
    assert "from template report.md.jinja" in report and (built / "figures" / "finite_time.png").is_file()
    results = json.loads((built / "results.json").read_text())
    # the C's pow calls per step: each joint's law and observer (3 for the paper's design), summed
    assert results["generated_c"]["arm"]["pow_calls_per_step"] == 6 and results["generated_c"]["arm_gpic"]["pow_calls_per_step"] == 0
    assert [g["joints"] for g in results["finite_time"]] == [[0, 1]]


def test_each_joint_peaks_below_a_tenth_of_the_baseline(built):
    """Issue 12's goal with an ideal sensor, both experiments, every joint."""
    rows = json.loads((built / "results.json").read_text())["experiments"]
    assert {(r["experiment"], r["joint"]) for r in rows} == {("offload", 0), ("offload", 1), ("onload", 0), ("onload", 1)}
    assert all(r["design_deg"] <= r["linear_deg"] / 10 for r in rows), rows


def test_m0_of_q_absorbs_only_the_model_error(built):
    """True arm = 0.8 × nominal ([rig] inertia_ratio): M_true⁻¹·M0(q) = 1.25·I at every q,
    by hand; the decentralised M0 leaves a gain error far beyond the f = 5 that fails."""
    errors = json.loads((built / "results.json").read_text())["gain_errors"]
    assert errors["design"] == pytest.approx([1.25, 1.25], rel=1e-12)
    lo, hi = errors["decentralised"]
    assert lo < 1 < 5 < hi


def test_verify_passes_leaving_no_temporary_folder_and_a_planted_fault_fails_it(tmp_path, capsys):
    # the passing verify runs in a process of its own with a TMPDIR of its own: none of its
    # temporary folders (the forked child's included) may be left when that process ends
    private = tmp_path / "tmp"
    private.mkdir()
    done = subprocess.run([*RFTC, "verify", str(EXAMPLE)], env={**os.environ, "TMPDIR": str(private)}, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert _rftc_dirs(private) == []
    faulty = tmp_path / "c"
    faulty.mkdir()
    for ext in ("h", "c"):
        text = (ROOT / f"generated/two-link-arm/arm.{ext}").read_text()
        if ext == "c":  # the coupling term of tau_0 left out
            assert "tau[0] = m[0] * v[0] + m[1] * v[1];" in text
            text = text.replace("tau[0] = m[0] * v[0] + m[1] * v[1];", "tau[0] = m[0] * v[0];")
        (faulty / f"arm.{ext}").write_text(text)
    capsys.readouterr()
    assert main(["verify", str(EXAMPLE), "--c-dir", str(faulty)]) == 1
    out = capsys.readouterr()
    assert "FAIL" in out.out and "failed (arm: replay tau, one sample" in out.err


def test_design_json_and_refusals(capsys):
    assert main(["design", str(EXAMPLE), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["joints"] == 2 and data["inertia"]["kind"] == "model" and len(data["per_joint"]) == 2
    assert data["per_joint"][0]["controller"]["gains"] == ["3600", "120"]
    assert main(["generate", str(EXAMPLE), "-o", "/nonexistent/never", "--target", "fortran"]) == 2
    assert "target: must be one of" in capsys.readouterr().err
    assert main(["sweep", str(EXAMPLE), "-o", "/nonexistent/never", "--vary", "sensor.bits=8"]) == 2
    assert "plant.joints" in capsys.readouterr().err


def test_the_sensor_robustness_section_states_the_medians_of_its_runs(built):
    """The default section: every joint's medians and quartiles are numpy's of the per-run
    rows results.json holds, and the report names the resolutions where they put the
    design's peak above the baseline's (the bundled arm: 2^12, measured)."""
    rob = json.loads((built / "results.json").read_text())["sensor_robustness"]
    assert rob["realisations"] == 8 and rob["bits"] == [12, 14, 16, 18, 20] and rob["runs"] == 5 * 8 * 2
    runs = rob["per_run"]
    assert len(runs) == rob["runs"] * 2  # a row per run and joint
    report = (built / "report.md").read_text()
    assert "## Sensor robustness" in report and (built / "figures" / "sensor_robustness.png").is_file()
    for joint in rob["joints"]:
        j, worse = joint["joint"], []
        for row in joint["rows"]:
            for variant in ("design", "baseline"):
                for metric in ("peak_error", "roughness"):
                    values = [r[metric] for r in runs if r["joint"] == j and r["bits"] == row["bits"] and r["variant"] == variant]
                    assert len(values) == 8
                    stats = row[variant][metric]
                    assert [stats["q1"], stats["median"], stats["q3"]] == pytest.approx(list(np.quantile(values, [0.25, 0.5, 0.75])), rel=1e-14)
            if row["design"]["peak_error"]["median"] > row["baseline"]["peak_error"]["median"]:
                worse.append(row["bits"])
        assert worse == [12]
        assert f"Joint {j}: with 2^12 counts the design's median peak error is larger than its linear baseline's" in report


def test_a_multi_joint_build_leaves_no_temporary_folder(build_run):
    """Every loop and library compiles in a temporary folder: none is left in TMPDIR after
    the build's process ended (its workers and forked verify children included). The
    build is the one the other tests read, not a second one."""
    assert _rftc_dirs(build_run[1]) == []


def test_traces_hold_every_run_per_joint_and_give_the_tables_peaks(built):
    """traces.parquet of the arm: every run of the study, one series per joint; each joint's
    peak |q − r| over the window recomputed from it is the experiments table's (a second path)."""
    import pyarrow.parquet as pq

    runs = pq.read_table(built / "traces.parquet").to_pandas()
    rows = json.loads((built / "results.json").read_text())["experiments"]
    assert set(runs.role) == {"design", "comparison", "decentralised", "comparison_decentralised"}
    assert set(runs.experiment) == {"offload", "onload", "gain_f0.85", "gain_f0.9", "gain_f1", "gain_f5"}
    for r in rows:
        for role, key in (("design", "design_deg"), ("comparison", "linear_deg")):
            one = runs[(runs.experiment == r["experiment"]) & (runs.role == role) & (runs.joint == r["joint"])]
            inside = (one.t >= 2.0) & (one.t <= 6.0)
            assert np.degrees(np.max(np.abs(one.output[inside] - one.r[inside]))) == pytest.approx(r[key], rel=1e-12)
