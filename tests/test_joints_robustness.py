"""The multi-joint build's sensor robustness: per-joint encoder offsets, the statistics, the verdict.

Expected values are computed here independently of the code under test: the readings from
the recorded true angles by the encoder's definition (reading + o·Δ = Δ·⌊(q + o·Δ)/Δ + ½⌋,
DESIGN.md §4 "Sensors"), the medians and quartiles with numpy from the per-run rows
grouped by their own bits/variant/joint columns, and the "worse" statement from tables
built so that the answer is known by construction.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from rftc.designer.joints import derive_joints, parse_any_text
from rftc.reporting.robustness import joints_robustness_section
from rftc.reporting.robustness import joints_table as table
from rftc.verification.experiments import rig_references
from rftc.verification.studies.sweep_runs import ARM_VARIANTS as VARIANTS
from rftc.verification.studies.sweep_runs import arm_encoder_loop as robustness_loop
from rftc.verification.studies.sweep_runs import arm_variant_rows as variant_rows
from rftc.verification.studies.sweep_runs import joint_offsets
from rftc.verification.studies.sweep_runs import run_arm_realisation as run_realisation

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = (ROOT / "examples" / "two-link-arm.toml").read_text()
SHORT, count = re.subn(r"^duration = 6 ", "duration = 3 ", EXAMPLE, flags=re.M)  # 30 000 samples a run
assert count == 1
BITS = (12, 16)
R = 3


@pytest.fixture(scope="module")
def design():
    return derive_joints(parse_any_text(SHORT))


@pytest.fixture(scope="module")
def rows(design):
    return [row for v in VARIANTS for row in variant_rows(design, v, BITS, R, 0)]


@pytest.mark.slow
def test_each_joint_reads_its_own_offset_and_both_designs_read_the_same(design):
    samples, bits = 3000, 10
    quantum = 2 * math.pi / 2**bits
    r = rig_references(design, samples)
    offsets = joint_offsets(0, 1, design.J)
    assert len(set(offsets)) == design.J and all(0 <= o < 1 for o in offsets)
    assert offsets != joint_offsets(0, 2, design.J) and offsets != joint_offsets(1, 1, design.J)
    for variant in VARIANTS:
        run = run_realisation(robustness_loop(design, variant), design, bits, offsets, r)
        o = np.array([float(v) for v in offsets]) * quantum  # each joint's zero, in rad
        np.testing.assert_allclose(run.y + o, quantum * np.floor((run.q + o) / quantum + 0.5), rtol=0, atol=1e-12)
        swapped = o[::-1]  # the other joint's zero does not explain the readings
        assert np.abs(run.y + swapped - quantum * np.floor((run.q + swapped) / quantum + 0.5)).max() > quantum / 10


@pytest.mark.slow
def test_rows_record_the_same_offsets_for_design_and_baseline(rows):
    def offsets(variant):
        return {(r["bits"], r["realisation"], r["joint"]): r["offset_counts"] for r in rows if r["variant"] == variant}

    design, baseline = offsets("design"), offsets("baseline")
    assert len(design) == len(BITS) * R * 2 and design == baseline
    assert len({v for (b, i, j), v in design.items() if b == BITS[0]}) == R * 2  # a draw per realisation and joint


def test_the_table_is_numpys_median_and_quartiles_of_the_rows(design, rows):
    rob = table(design, rows, R, BITS, 0.0)
    for j, per_joint in enumerate(rob.joints):
        for k, b in enumerate(BITS):
            row = per_joint.rows[k]
            assert row.bits == b
            assert row.half_count == pytest.approx(180 / 2**b, rel=1e-12)  # half a count of 2^b per revolution, degrees
            for variant, stats in (("design", row.design), ("baseline", row.baseline)):
                for metric in ("peak_error", "roughness"):
                    values = np.array([r[metric] for r in rows if r["variant"] == variant and r["bits"] == b and r["joint"] == j])
                    assert values.size == R
                    q1, q3 = np.quantile(values, [0.25, 0.75], method="linear")
                    assert stats[metric]["median"] == pytest.approx(np.median(values), rel=1e-15)
                    assert (stats[metric]["q1"], stats[metric]["q3"]) == pytest.approx((q1, q3), rel=1e-15)


@pytest.mark.slow
def test_fixed_seeds_reproduce_the_runs(design, rows):
    again = variant_rows(design, "baseline", BITS[:1], R, 0)
    assert again == [r for r in rows if r["variant"] == "baseline" and r["bits"] == BITS[0]]
    other = variant_rows(design, "baseline", BITS[:1], R, 1)
    assert [r["offset_counts"] for r in other] != [r["offset_counts"] for r in again]


def _rows(peaks: dict[tuple[str, int, int], list[float]]) -> list[dict[str, object]]:
    """Per-run rows with the given peak errors per (variant, bits index, joint)."""
    out = []
    for (variant, k, j), values in peaks.items():
        for i, v in enumerate(values):
            point = 2 * k + VARIANTS.index(variant)
            out.append(
                {
                    "point": point,
                    "variant": variant,
                    "bits": 0,
                    "realisation": i,
                    "joint": j,
                    "certified": True,
                    "diverged": False,
                    "stable": True,
                    "peak_error": v,
                    "roughness": 0.1,
                }
            )
    return out


def _statements(design, peaks) -> list[str]:
    section, _ = joints_robustness_section(table(design, _rows(peaks), 3, (14, 16), 0.0), ("arm", "arm_gpic"))
    return [b.text for b in section.blocks if b.kind == "para" and b.text.startswith("Joint ")]


@pytest.mark.slow
def test_the_worse_statement_follows_the_medians(design):
    same = [0.1, 0.1, 0.1]
    # joint 0 at 2^14: the design's median 0.3 above the baseline's 0.2; every other cell
    # has the design below. Joint 1 at 2^16: one wild design run (mean 3.4 > 0.2) but a
    # median of 0.1, below the baseline's: not worse.
    peaks = {
        ("design", 0, 0): [0.3, 0.31, 0.29],
        ("baseline", 0, 0): [0.2, 0.2, 0.2],
        ("design", 1, 0): same,
        ("baseline", 1, 0): [0.2, 0.2, 0.2],
        ("design", 0, 1): same,
        ("baseline", 0, 1): [0.2, 0.2, 0.2],
        ("design", 1, 1): [0.1, 0.1, 10.0],
        ("baseline", 1, 1): [0.2, 0.2, 0.2],
    }
    joint0, joint1 = _statements(design, peaks)
    assert joint0.startswith("Joint 0: with 2^14 counts the design's median peak error is larger than its linear baseline's")
    assert "2^16" not in joint0.split(".")[0]
    assert joint1.startswith("Joint 1: at every resolution in the table the design's median peak error is below its baseline's")


@pytest.mark.slow
def test_a_table_where_the_design_holds_says_so(design):
    peaks = {(v, k, j): ([0.05] * 3 if v == "design" else [0.2] * 3) for v in VARIANTS for k in (0, 1) for j in (0, 1)}
    assert all("at every resolution in the table the design's median peak error is below" in s for s in _statements(design, peaks))


def test_the_criterion_is_each_joints_own():
    """Joint 1 with a linear observer (ι = 0): the criterion never flags it (its count-level
    gain Δ^0 = 1 is the linear observer's), while joint 0 (ι = −2/15) is flagged where R =
    ω_o·Δ^ι / (c_1·Δ^(ρ_1−1))^(1/n) > 0.9, R computed here from the joint's numbers."""
    text = SHORT.replace("[sampling]", "[joint.1.observer]\niota = 0\n\n[sampling]", 1)
    design = derive_joints(parse_any_text(text))
    bits = (12, 14, 16)
    peaks = {(v, k, j): [0.1] * 3 for v in VARIANTS for k in range(len(bits)) for j in (0, 1)}
    rob = table(design, _rows(peaks), 3, bits, 0.0)
    j0 = design.joints[0]
    for row in rob.joints[0].rows:
        delta = 2 * math.pi / 2**row.bits
        omega_o = float(j0.ell[-1]) ** (1 / j0.N) * delta ** float(j0.spec.observer.iota)
        omega_c = (float(j0.c[0]) * delta ** (float(j0.rho[0]) - 1)) ** (1 / j0.n)
        assert row.ratio == pytest.approx(omega_o / omega_c, rel=1e-12)
        assert row.coarse == (omega_o / omega_c > 0.9)
    assert [r.coarse for r in rob.joints[0].rows] == [True, True, False]  # the example's 2^12, 2^14
    assert not any(r.coarse for r in rob.joints[1].rows)
