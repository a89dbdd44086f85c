"""The public Python API and the one import name the distribution installs."""

from __future__ import annotations

import sysconfig
from importlib.metadata import distributions

import pytest

import rftc


def test_the_distribution_installs_one_top_level_package():
    # Look in the environment's site-packages, not in a checkout's rftc.egg-info on sys.path.
    (dist,) = [d for d in distributions(path=[sysconfig.get_paths()["purelib"]]) if d.metadata["Name"] == "rftc"]
    tops = {f.parts[0] for f in dist.files or [] if f.suffix == ".py" and ".dist-info" not in f.parts[0] and "__editable__" not in f.name}
    # An editable install records only its finder; a wheel install records every module.
    assert tops <= {"rftc"}, tops


@pytest.mark.parametrize("name", rftc.__all__)
def test_every_public_name_resolves(name):
    assert getattr(rftc, name) is not None


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError):
        rftc.no_such_thing  # noqa: B018


def test_certified_design_refuses_a_design_that_is_not_hurwitz(tmp_path):
    from spec_docs import minimal_doc, write

    doc = minimal_doc()
    doc["controller"] = {"rho": "9/10", "gains": [-1, 1]}  # s^2 + s - 1 has a root at +0.618
    path = write(doc, tmp_path / "bad.toml")
    with pytest.raises(rftc.CheckFailed):
        rftc.certified_design(path)


def test_generate_gives_the_linear_baseline_on_request(example_path):
    design = rftc.certified_design(example_path, linear=True)
    assert design.is_linear and design.name.endswith("_gpic")
    assert f"{design.name}.c" in rftc.generate(design)


def test_every_lazy_export_of_verification_resolves():
    import rftc.verification as v

    for name in v.__all__:
        assert getattr(v, name) is not None, name
