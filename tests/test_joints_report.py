"""The arm's report sections that depend on a joint's law alone (the finite-time claim, the
symbolic gains) are made once per group of joints sharing that law, each with its own figure."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

from rftc.commands.build import claim_figures_of, joint_groups
from rftc.pipeline import certified_any

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two-link-arm.toml"


def test_joints_with_one_law_are_one_group_with_the_single_joints_figure():
    groups = joint_groups(certified_any(EXAMPLE))
    assert [joints for joints, _ in groups] == [[0, 1]]
    assert list(claim_figures_of(groups).values()) == ["figures/finite_time.png"]


def test_a_joint_with_its_own_poles_is_a_group_of_its_own(tmp_path):
    data = tomllib.loads(EXAMPLE.read_text())
    data.setdefault("joint", {})["1"] = {"controller": {"poles": {"bandwidth": 40}}}
    spec = tmp_path / "arm.toml"
    spec.write_text(tomli_w.dumps(data))
    design = certified_any(spec)
    groups = joint_groups(design)
    assert [joints for joints, _ in groups] == [[0], [1]]
    # each group's design is its joint's: the elbow's controller gains are those of bandwidth 40 (40², 2·40)
    assert [str(c) for c in groups[1][1].c] == ["1600", "80"] and [str(c) for c in groups[0][1].c] == ["3600", "120"]
    assert sorted(claim_figures_of(groups).values()) == ["figures/finite_time_joint0.png", "figures/finite_time_joint1.png"]
