"""codegen.tunable: the spec's rules, the C's set functions, their rounding against a
regeneration at the same value, and verification against the reference at run-time values."""

from __future__ import annotations

import copy
import ctypes
import math
import random
import re
import shutil
import tomllib
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from c_harness import STRICT, run
from spec_docs import example_doc, minimal_doc, write

from rftc.designer.codegen import generate_files
from rftc.designer.design import Design, derive
from rftc.designer.errors import EXIT_BAD_INPUT, SpecError
from rftc.designer.spec.at import at_values
from rftc.designer.spec.model import parse_spec
from rftc.designer.targets.c99.printer import C99Printer
from rftc.designer.targets.c99.target import state_layout
from rftc.designer.targets.c99.tune import sections
from rftc.designer.tunable import OK, OUTSIDE, UNREPRESENTABLE, value_in_c
from rftc.verification.harness.build import CLibrary, build_library, state_type
from rftc.verification.harness.files import write_tree


def _doc(tunable: list, scalar: str = "double", scheme: str = "euler") -> dict:
    doc = example_doc()
    doc["codegen"] = {"scalar": scalar, "scheme": scheme, "tunable": tunable}
    return doc


def _design(tunable: list, scalar: str = "double") -> Design:
    return derive(parse_spec(_doc(tunable, scalar)))


def _lib(design: Design, folder: Path, setup: tuple = ()) -> CLibrary:
    write_tree(folder, generate_files(design))
    return build_library(folder, design.name, setup=setup)


def _gains(state: ctypes.Structure) -> tuple[list[float], list[float]]:
    return list(state.ell), list(state.c)


# ---- the spec's rules --------------------------------------------------------------------


def _chain(kappa: bool = False, **observer: object) -> dict:
    doc = minimal_doc(2, 3)
    doc["observer"]["poles"] = {"bandwidth": 40, **({"kappa": 50} if kappa else {}), **observer}
    return doc


@pytest.mark.parametrize(
    ("edit", "tunable", "message"),
    [
        (None, "observer.bandwidth", r"^codegen\.tunable: must be an array of parameter names, got observer\.bandwidth$"),
        (None, ["observer.omega"], r"^codegen\.tunable\[0\]: must be one of observer\.bandwidth, observer\.damping, observer\.kappa, controller\.bandwidth"),
        (None, [3], r"^codegen\.tunable\[0\]: must be one of .*, got 3$"),
        (None, ["observer.bandwidth", "observer.bandwidth"], r"^codegen\.tunable\[1\]: must not repeat an earlier entry, got observer\.bandwidth$"),
        (
            "poles",
            ["observer.bandwidth"],
            r"^codegen\.tunable\[0\]: must name a parameter of a polynomial stated in bandwidth form .*; observer states poles, got",
        ),
        (
            "gains",
            ["controller.bandwidth"],
            r"^codegen\.tunable\[0\]: must name a parameter of a polynomial stated in bandwidth form .*; controller states gains, got",
        ),
        (None, ["observer.kappa"], r"^codegen\.tunable\[0\]: must name a parameter the gains depend on; observer\.poles\.kappa is not stated, so κ = ω"),
        (None, ["controller.kappa"], r"^codegen\.tunable\[0\]: must name a parameter the gains depend on; controller\.poles has even degree 2"),
        ("implicit", ["observer.bandwidth"], r"^codegen\.tunable: works with codegen\.scheme euler or rk4 only .*, got implicit$"),
    ],
)
def test_bad_tunable_lists_are_refused_naming_the_entry_and_the_rule(edit, tunable, message):
    doc = _chain()
    doc["codegen"] = {"tunable": tunable}
    if edit == "poles":
        doc["observer"]["poles"] = [-40, -41, -42, -43, -44]
    elif edit == "gains":
        doc["controller"]["gains"] = doc["controller"].pop("poles") and [100, 20]
    elif edit == "implicit":
        doc["codegen"]["scheme"] = "implicit"
    with pytest.raises(SpecError, match=message) as exc:
        parse_spec(doc)
    assert exc.value.exit_code == EXIT_BAD_INPUT


def test_degree_one_has_no_damping_and_a_stated_kappa_is_its_only_parameter():
    doc = minimal_doc(1, 1)
    doc["controller"]["poles"] = {"bandwidth": 10}
    doc["codegen"] = {"tunable": ["controller.damping"]}
    with pytest.raises(SpecError, match=r"controller\.poles has degree 1: p\(s\) = s \+ κ with κ = ω"):
        parse_spec(doc)
    doc["controller"]["poles"] = {"bandwidth": 10, "kappa": 12}
    doc["codegen"] = {"tunable": ["controller.bandwidth"]}
    with pytest.raises(SpecError, match=r"controller\.poles has degree 1: p\(s\) = s \+ κ, got controller\.bandwidth"):
        parse_spec(doc)
    doc["codegen"] = {"tunable": ["controller.kappa"]}
    assert parse_spec(doc).codegen.tunable == ("controller.kappa",)


def test_a_scheme_override_to_implicit_is_refused_too():
    import dataclasses

    spec = parse_spec(_doc(["observer.bandwidth"]))
    with pytest.raises(SpecError, match=r"^codegen\.tunable: works with codegen\.scheme euler or rk4 only"):
        dataclasses.replace(spec.codegen, scheme="implicit")


def test_the_cli_exits_2_with_one_line(tmp_path, capsys):
    from rftc.cli import main

    path = write(_doc(["observer.kappa", "observer.kappa"]), tmp_path / "bad.toml")
    assert main(["generate", str(path), "-o", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["rftc generate: codegen.tunable[1]: must not repeat an earlier entry, got observer.kappa"] and not (tmp_path / "out").exists()
    path = write(_doc(["observer.kappa"]), tmp_path / "good.toml")
    assert main(["generate", str(path), "-o", str(tmp_path / "out"), "--scheme", "implicit"]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err.strip().startswith("rftc generate: codegen.tunable: works with codegen.scheme euler or rk4 only")
    assert not (tmp_path / "out").exists()


def test_an_empty_list_leaves_the_c_as_it_was():
    plain = generate_files(derive(parse_spec(example_doc())))
    empty = generate_files(_design([]))
    banner = re.compile(r"spec sha256 \w+")
    assert {k: banner.sub("", v) for k, v in plain.items()} == {k: banner.sub("", v) for k, v in empty.items()}


# ---- the C: compilers, layout, init --------------------------------------------------------

ALL = ["observer.bandwidth", "controller.bandwidth", "observer.damping", "observer.kappa", "controller.damping"]


@pytest.mark.parametrize(("scalar", "scheme"), [("double", "euler"), ("float", "rk4")])
def test_the_tunable_c_builds_warning_free_with_gcc_clang_and_as_cpp(tmp_path, scalar, scheme):
    design = derive(parse_spec(_doc(ALL, scalar, scheme)))
    write_tree(tmp_path, generate_files(design))
    for cc in ("gcc", "clang"):
        if shutil.which(cc):
            run([cc, *STRICT, "-c", "paper.c", "-o", f"{cc}.o"], cwd=tmp_path)
    (tmp_path / "use.cpp").write_text('#include "paper.h"\nint main() { paper_state s; paper_init(&s, 0); return paper_set_observer_bandwidth(&s, 130); }\n')
    run(["g++", "-Wall", "-Wextra", "-Werror", "-c", "use.cpp", "-o", "use.o"], cwd=tmp_path)
    source = (tmp_path / "paper.c").read_text()
    assert "malloc" not in source and not re.search(r"^static (?!void|int|inline)", source, re.M)  # no heap, no static data


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_ctypes_mirror_of_the_tunable_state_matches_the_compiler(tmp_path, scalar):
    design = derive(parse_spec(_doc(ALL, scalar)))
    write_tree(tmp_path, generate_files(design))
    layout = state_layout(True)
    prints = "".join(f'    printf("%lu\\n", (unsigned long)offsetof(paper_state, {f.name}));\n' for f in layout)
    (tmp_path / "probe.c").write_text(
        f'#include <stddef.h>\n#include <stdio.h>\n#include "paper.h"\nint main(void)\n{{\n    printf("%lu\\n", (unsigned long)sizeof(paper_state));\n{prints}    return 0;\n}}\n'
    )
    run(["gcc", *STRICT, "probe.c", "-o", "probe"], cwd=tmp_path)
    size, *offsets = (int(v) for v in run(["./probe"], cwd=tmp_path).split())
    State = state_type(design.N, ctypes.c_float if scalar == "float" else ctypes.c_double, design.n, len(ALL))
    assert ctypes.sizeof(State) == size and [getattr(State, f.name).offset for f in layout] == offsets


def test_init_sets_the_spec_gains_and_parameters(tmp_path):
    design = _design(ALL)
    lib = _lib(design, tmp_path)
    state = lib.init(0.0)
    # the exact gains rounded once (CPython's int/int division rounds correctly)
    assert _gains(state) == ([float(v) for v in design.ell], [float(v) for v in design.c])
    assert list(state.param) == [120.0, 60.0, 1.0, 120.0, 1.0]


# ---- rounding: set(v) against a regeneration at v ------------------------------------------


def test_the_rounding_counts_by_hand():
    # bandwidth only, ζ_o = 1 and κ_o = 120 stated: p_o = (s + 120)(s + ω)⁴, so
    # l_1 = 120 + 4ω (4ω exact, one addition): 1; l_2 = 480ω + 6ω² (480·ω: 1, ω²·6: 2, one
    # addition each): 3; l_3 = 4ω³ + 720ω² (2 and 2, + 1): 3; l_4 = ω⁴ + 480ω³ (3 and 3, + 1): 4;
    # l_5 = 120·ω⁴ (3 + 1): 4; c_1 = ω²: 1, c_2 = 2ω: exact
    design = _design(["observer.bandwidth", "controller.bandwidth"])
    obs, ctrl = sections(design, C99Printer(design).literal)
    assert [g.roundings for g in obs.gains] == [1, 3, 3, 4, 4] and [g.expression for g in obs.gains][:2] == [
        "4.0 * omega_o + 120.0",
        "480.0 * omega_o + 6.0 * omega_o_2",
    ]
    assert [g.roundings for g in ctrl.gains] == [1, 0]


def _exact(design: Design, settings: dict[str, Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    d = derive(at_values(design.spec, settings))
    return list(d.ell), list(d.c)


def _ulps(computed: float, exact: Fraction, scalar: str) -> float:
    """|computed − RN(exact)| in ulps of RN(exact), in the scalar type."""
    if scalar == "float":
        rounded = np.float32(float(exact))  # a float regeneration's literal: RN_float(RN_double(g))
        return abs(float(np.float32(computed)) - float(rounded)) / float(np.spacing(rounded))
    rounded_d = float(exact)
    return abs(computed - rounded_d) / math.ulp(rounded_d)


VALUES = [100.0, 127.3, 150.0, 0.1, 3.0e4]
CHAIN = Path(__file__).resolve().parents[1] / "examples" / "chain-n3m2.toml"


def _regenerated(doc: dict, settings: dict[str, float], folder: Path) -> ctypes.Structure:
    """The state after init of the C generated from ``doc`` with ``settings`` written into its
    text as exact decimals of the doubles the set functions received (an independent path:
    TOML, parse, derive, print the literals, compile)."""
    doc = copy.deepcopy(doc)
    for parameter, value in settings.items():
        section, key = parameter.split(".")
        doc[section]["poles"][key] = str(Decimal(value))
    return _lib(derive(parse_spec(doc)), folder).init(0.0)


@pytest.mark.parametrize("example", ["paper", "chain"])
def test_set_gives_the_gains_of_a_regeneration_at_the_value(tmp_path, example):
    # for each v: the tunable C set to v, against the C regenerated from the spec at v (read
    # after its init); bit-identical where one rounding makes the gain, within K + 1/2 ulp
    # elsewhere. The chain states no κ, so there κ follows ω in both.
    tunable = ["observer.bandwidth", "controller.bandwidth"]
    doc = _doc(tunable) if example == "paper" else tomllib.loads(CHAIN.read_text()) | {"codegen": {"tunable": tunable}}
    design = derive(parse_spec(doc))
    lib = _lib(design, tmp_path / "tuned")
    obs, ctrl = sections(design, C99Printer(design).literal)
    bounds = [g.roundings for g in obs.gains] + [g.roundings for g in ctrl.gains]
    identical = 0
    for i, v in enumerate(VALUES):
        state = lib.init(0.0)
        settings = {"observer.bandwidth": v, "controller.bandwidth": v / 4}
        for p, value in settings.items():
            assert lib.set(state, p, value) == OK
        got, want = _gains(state), _gains(_regenerated(doc, settings, tmp_path / f"regen{i}"))
        exact = _exact(design, {p: Fraction(value) for p, value in settings.items()})
        for c, r, g, k in zip(got[0] + got[1], want[0] + want[1], exact[0] + exact[1], bounds, strict=True):
            assert r == float(g)  # the regeneration prints the exact gain rounded once
            if k <= 1:
                assert c == r, (v, c, r, k)
            assert abs(c - r) <= (k + 0.5) * math.ulp(r), (v, c, r, k)
            identical += c == r
    assert identical >= len(VALUES) * sum(k <= 1 for k in bounds)


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_the_rounding_bound_holds_over_many_values(tmp_path, scalar):
    # 300 log-uniform values per parameter (seed 16) over 8 decades, every parameter tunable
    design = _design(ALL, scalar)
    lib = _lib(design, tmp_path)
    obs, ctrl = sections(design, C99Printer(design).literal)
    bounds = [g.roundings for g in obs.gains] + [g.roundings for g in ctrl.gains]
    rng = random.Random(16)
    worst = [0.0] * len(bounds)
    for _ in range(300):
        values = {p: 10.0 ** rng.uniform(-2, 6 if p.endswith("bandwidth") else 2) for p in ALL}
        state = lib.init(0.0)
        for p, v in values.items():
            assert lib.set(state, p, v) == OK, (p, v)
        exact = _exact(design, {p: value_in_c(Fraction(v), scalar) for p, v in values.items()})
        got = _gains(state)
        for j, (c, g, k) in enumerate(zip(got[0] + got[1], exact[0] + exact[1], bounds, strict=True)):
            ulps = _ulps(c, g, scalar)
            if k <= 1:
                assert ulps == 0, (values, j, c, float(g))
            assert ulps <= k + 0.5, (values, j, c, float(g), k)
            worst[j] = max(worst[j], ulps)
    assert max(w for w, k in zip(worst, bounds, strict=True) if k > 1) > 0  # the bound is not vacuous: some gains do differ


def test_values_outside_the_certified_set_are_refused_and_change_nothing(tmp_path):
    lib = _lib(_design(["observer.bandwidth", "controller.bandwidth"]), tmp_path)
    state = lib.init(0.0)
    assert lib.set(state, "observer.bandwidth", 150.0) == OK
    before = bytes(state)
    for bad in (0.0, -0.0, -1.0, float("nan"), float("inf"), -float("inf")):
        assert lib.set(state, "observer.bandwidth", bad) == OUTSIDE and bytes(state) == before, bad
        assert lib.set(state, "controller.bandwidth", bad) == OUTSIDE and bytes(state) == before, bad
    # inside the set but not representable: ℓ_5 = 120·ω⁴ overflows, or underflows to a subnormal or 0
    for huge_or_tiny in (1e80, 1e-80, 5e-324):
        assert lib.set(state, "observer.bandwidth", huge_or_tiny) == UNREPRESENTABLE and bytes(state) == before
    assert lib.set(state, "controller.bandwidth", 1e200) == UNREPRESENTABLE and bytes(state) == before


# ---- verification at run-time values --------------------------------------------------------


def _failed(reports) -> list[str]:
    return [f"{c.design}: {c.name}" for r in reports for c in r.checks if not c.passed]


@pytest.fixture(scope="module")
def tuned_paper() -> Design:
    return _design(["observer.bandwidth"])


@pytest.mark.slow
@pytest.mark.parametrize("omega", ["100", "127.3", "140"])
def test_the_set_c_passes_verify_against_the_reference_regenerated_at_three_bandwidths(tuned_paper, omega):
    from rftc.pipeline import verify

    reports = verify(tuned_paper, settings={"observer.bandwidth": Fraction(omega)})
    assert not _failed(reports) and len(reports) == 2
    assert all(c.value is None or c.value < 1e-9 for c in reports[0].checks if "one sample" in c.name)


def test_verify_at_a_value_fails_when_the_set_function_has_a_wrong_coefficient(tuned_paper, tmp_path):
    from rftc.pipeline import verify

    files = generate_files(tuned_paper)
    source = files["paper.c"]
    planted = source.replace("(paper_real)480.0 * omega_o + (paper_real)6.0 * omega_o_2", "(paper_real)480.0 * omega_o + (paper_real)6.00001 * omega_o_2")
    assert planted != source
    write_tree(tmp_path, {**files, "paper.c": planted})
    reports = verify(tuned_paper, c_dir=tmp_path, settings={"observer.bandwidth": Fraction(130)})
    assert "paper: replay x^ step, one sample" in _failed(reports)
    # and the very same C passes at the spec's own value, where its set function is not called
    assert not [f for f in _failed(verify(tuned_paper, c_dir=tmp_path)) if f.startswith("paper:")]


@pytest.mark.slow
def test_verify_without_the_set_call_fails_against_the_reference_at_the_value(tuned_paper, tmp_path):
    # the check is sensitive to the run-time value at all: the C at its init gains (ω_o = 120)
    # against the reference regenerated at ω_o = 130
    from rftc.verification.checks.verify import verify_design
    from rftc.verification.experiments import paper_experiment

    write_tree(tmp_path, generate_files(tuned_paper))
    at130 = derive(at_values(tuned_paper.spec, {"observer.bandwidth": Fraction(130)}))
    report = verify_design(at130, tmp_path, "test", paper_experiment(at130.spec, 1))
    assert "paper: replay x^ step, one sample" in [f"{c.design}: {c.name}" for c in report.checks if not c.passed]


def test_verify_set_names_must_be_tunable(tmp_path, capsys):
    from rftc.cli import main

    path = write(_doc(["observer.bandwidth"]), tmp_path / "t.toml")
    assert main(["verify", str(path), "--set", "controller.bandwidth=70"]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err.strip() == "rftc verify: --set: must name a parameter of codegen.tunable (observer.bandwidth), got controller.bandwidth"
    assert main(["verify", str(path), "--set", "observer.bandwidth=-3"]) == EXIT_BAD_INPUT
    assert "observer.bandwidth must be > 0" in capsys.readouterr().err
    assert main(["verify", str(path), "--set", "observer.bandwidth"]) == EXIT_BAD_INPUT


def test_the_python_target_mirrors_the_tunable_state(tmp_path):
    import importlib.util

    design = _design(["observer.bandwidth"])
    write_tree(tmp_path, generate_files(design, "python"))
    spec = importlib.util.spec_from_file_location("paper", tmp_path / "paper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ctrl = module.Controller(0.0)
    # init writes the gains and the parameter where the mirror reads them
    assert list(ctrl._state.ell) == [float(v) for v in design.ell] and list(ctrl._state.c) == [3600.0, 120.0] and list(ctrl._state.param) == [120.0]
    ctrl.set("observer.bandwidth", 130.0)
    assert ctrl._state.ell[0] == 640.0 and list(ctrl._state.param) == [130.0]  # l_1 = 120 + 4·130
    for bad, rule in (("observer.bandwidth", "outside the certified set"), ("controller.bandwidth", "must be one of observer.bandwidth")):
        with pytest.raises(ValueError, match=rule):
            ctrl.set(bad, -1.0)
    assert ctrl._state.ell[0] == 640.0


def test_the_fmu_and_cortex_targets_carry_the_tunable_c_and_build(tmp_path):
    import subprocess
    import sys
    import zipfile

    from rftc.designer.targets.cortex_m4f.target import CFLAGS, CPU_FLAGS
    from rftc.pipeline import generate

    design = _design(["observer.bandwidth"], "float")
    c99 = generate_files(design)
    fmu = generate(design, "fmu")["paper.fmu"]
    (tmp_path / "paper.fmu").write_bytes(fmu)
    with zipfile.ZipFile(tmp_path / "paper.fmu") as archive:
        assert archive.read("sources/paper.c").decode() == c99["paper.c"]
    proc = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(tmp_path / "paper.fmu")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    m4 = generate_files(design, "cortex-m4f")
    assert m4["paper.c"] == c99["paper.c"]
    if shutil.which("arm-none-eabi-gcc"):
        write_tree(tmp_path / "m4", m4)
        run(["arm-none-eabi-gcc", *CPU_FLAGS, *CFLAGS, "-Werror", "-c", "paper.c", "-o", "paper.o"], cwd=tmp_path / "m4")


def test_rftc_design_names_the_set_functions():
    from rftc.designer.summary import format_summary

    text = format_summary(_design(["observer.bandwidth", "controller.damping"]))
    assert "run-time    codegen.tunable: observer.bandwidth, controller.damping (paper_set_observer_bandwidth, paper_set_controller_damping" in text
    assert "run-time" not in format_summary(_design([]))
