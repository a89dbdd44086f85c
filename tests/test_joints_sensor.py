"""The multi-joint C loop reads every joint through the rig's sensor (encoder, noise, delay).

Expected readings are computed here from the recorded true angles, by the sensors'
definitions (DESIGN.md §4 "Sensors"): an encoder of 2^b counts per revolution returns
Δ·⌊q/Δ + 1/2⌋ (Δ = 2π/2^b, zero offset); a noise sensor q + σ·ν with ν the seeded draws;
a delay of d samples reads at k what was measured at max(k − d, 0).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from rftc.cli import main
from rftc.designer.codegen import generate_files
from rftc.designer.joints import derive_joints, parse_any_text
from rftc.verification.experiments import SUBSTEPS, rig_references
from rftc.verification.harness.joints_cloop import JointsCLoop
from rftc.verification.plants.arm import arm_plant
from rftc.verification.plants.sensors import noise_sequence

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = (ROOT / "examples" / "two-link-arm.toml").read_text()
SAMPLES = 3000


def _with_sensor(table: str) -> str:
    text, count = re.subn(r'sensor = \{ kind = "ideal" \}', f"sensor = {table}", EXAMPLE)
    assert count == 1
    return text


def _run(text: str):
    design = derive_joints(parse_any_text(text))
    rig, ts = design.spec.rig, float(design.spec.ts)
    loop = JointsCLoop(dict(generate_files(design)), design, arm_plant(rig, ts, SUBSTEPS))
    r = rig_references(design, SAMPLES)
    return loop.run(r, ts, None, noise_sequence(rig.sensor, SAMPLES, design.J)), rig


@pytest.mark.parametrize("delay", [0, 3])
def test_an_encoder_quantises_every_joint_and_delays_it(delay):
    run, _ = _run(_with_sensor(f'{{ kind = "encoder", bits = 10, delay = {delay} }}'))
    quantum = 2 * math.pi / 2**10
    measured = quantum * np.floor(run.q / quantum + 0.5)
    lagged = measured[np.maximum(np.arange(SAMPLES) - delay, 0)]
    np.testing.assert_array_equal(run.y, lagged)
    assert np.abs(run.y - run.q).max() > quantum / 4  # the readings are not the angles


def test_a_noise_sensor_adds_its_seeded_draws_per_joint():
    run, _ = _run(_with_sensor('{ kind = "noise", sigma = "1e-4", seed = 7 }'))
    nu = np.random.default_rng(7).standard_normal((SAMPLES, 2))
    np.testing.assert_allclose(run.y, run.q + 1e-4 * nu, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_build_reports_the_encoder_and_still_verifies_on_the_ideal_sensor(tmp_path):
    spec = tmp_path / "arm12.toml"
    spec.write_text(_with_sensor('{ kind = "encoder", bits = 12 }'))
    # without the sensor-robustness section (tests/test_joints_build.py has it): two builds cheaper
    assert main(["build", str(spec), "-o", str(tmp_path / "out"), "--sensor-realisations", "0"]) == 0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "every joint reads through the 12-bit encoder" in report and "one realisation" in report
    assert "## Sensor robustness" not in report and not (tmp_path / "out" / "figures" / "sensor_robustness.png").exists()
    ideal = tmp_path / "ideal"
    (tmp_path / "ideal.toml").write_text(EXAMPLE)
    assert main(["build", str(tmp_path / "ideal.toml"), "-o", str(ideal), "--sensor-realisations", "0"]) == 0

    def peaks(md: str) -> list[float]:
        table = md.split("## Experiment 1: offload", 1)[1].split("\n## ", 1)[0]  # not the headline's cells
        rows = [line.split("|") for line in table.splitlines() if line.startswith(("| 0 |", "| 1 |"))]
        return [float(cells[2]) for cells in rows]

    # 12 bits: a count is 0.088°, far above the ideal loop's 0.007° and 0.025° peaks
    assert len(peaks(report)) == 2 and all(p > 0.04 for p in peaks(report)), peaks(report)
    assert all(p < 0.03 for p in peaks((ideal / "report.md").read_text()))
