"""Every order n, m in 1..4, finite-time and linear, double and float, Euler, RK4 and implicit:
strict C99 with gcc (and clang where installed), the header as C++, the example built
by the Makefile and by CMake and run.

What is built for which variants (the text-only checks read all 192 of them):

- The compilers see a covering array of 16 variants (``MATRIX``), not all 192: every
  (n, m) cell once, every pair of values of any two of the five factors at least once, and
  every (kind, scalar, scheme) combination at least once (a test below checks all three
  properties of the list). The templates branch on the order (array sizes, loops over the
  estimates and powers), on the kind (no ``pow`` for the linear design), the scalar (the
  libm wrappers, literal suffixes) and the scheme (the update program, the Newton solve);
  a warning comes from one branch or from two meeting (float with implicit, n = 1 with
  RK4), and the array holds every such pair and every branch triple of kind, scalar and
  scheme. With all 192 this file took 157 s of CPU (all passing when the array replaced
  them), with the array 33 s.
- CMake builds one variant: ``cmakelists.txt.jinja`` substitutes only the design's name,
  and the C it compiles is the C the Makefile builds for the whole array under the same
  flags; one configure and build shows that the CMakeLists.txt works.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path

import pytest
from c_harness import STRICT, run, write
from conftest import shared_folder
from spec_docs import example_doc, minimal_doc

from rftc.designer.design import derive
from rftc.designer.spec.model import parse_spec
from rftc.designer.targets.c99.printer import call_sites
from rftc.designer.targets.c99.target import libm_calls_per_step, pow_calls_per_step

pytestmark = pytest.mark.slow  # the compile matrix: tens of seconds of gcc, clang and g++

FACTORS = (range(1, 5), range(1, 5), ("ft", "lin"), ("double", "float"), ("euler", "rk4", "implicit"))
VARIANTS = list(itertools.product(*FACTORS))

#: The variants the compilers see (module docstring): found by a seeded random search over
#: assignments of the 12 (kind, scalar, scheme) combinations to the 16 (n, m) cells and
#: written out, so that the list is read here and not recomputed.
MATRIX = [
    (1, 1, "ft", "float", "implicit"),
    (1, 2, "lin", "float", "implicit"),
    (1, 3, "ft", "double", "euler"),
    (1, 4, "ft", "float", "rk4"),
    (2, 1, "lin", "double", "rk4"),
    (2, 2, "ft", "float", "euler"),
    (2, 3, "ft", "double", "implicit"),
    (2, 4, "lin", "double", "euler"),
    (3, 1, "lin", "double", "implicit"),
    (3, 2, "ft", "double", "rk4"),
    (3, 3, "ft", "double", "rk4"),
    (3, 4, "lin", "float", "euler"),
    (4, 1, "ft", "float", "euler"),
    (4, 2, "lin", "float", "rk4"),
    (4, 3, "lin", "float", "euler"),
    (4, 4, "lin", "double", "implicit"),
]

#: The one variant CMake builds (module docstring): the paper's orders.
CMAKE_VARIANT = (2, 3, "ft", "double", "euler")


def variant_design(n: int, m: int, kind: str, scalar: str, scheme: str):
    doc = minimal_doc(n, m)
    doc["name"] = variant_name(n, m, kind, scalar, scheme)
    doc["codegen"] = {"scalar": scalar, "scheme": scheme}
    if kind == "lin":
        doc["controller"]["rho"] = 1
        doc["observer"]["iota"] = 0
    return derive(parse_spec(doc))


def _write_variants(root: Path) -> None:
    for v in VARIANTS:
        design = variant_design(*v)
        write(design, root / design.name)


def variant_name(n: int, m: int, kind: str, scalar: str, scheme: str) -> str:
    return f"t{n}{m}_{kind}_{scalar}_{scheme}"


MATRIX_NAMES = {variant_name(*v) for v in MATRIX}


def test_the_matrix_covers_every_cell_every_pair_and_every_branch_triple():
    assert len(set(MATRIX)) == len(MATRIX) and set(MATRIX) <= set(VARIANTS)
    assert {(v[0], v[1]) for v in MATRIX} == set(itertools.product(*FACTORS[:2]))
    for i, j in itertools.combinations(range(len(FACTORS)), 2):
        assert {(v[i], v[j]) for v in MATRIX} == set(itertools.product(FACTORS[i], FACTORS[j])), (i, j)
    assert {v[2:] for v in MATRIX} == set(itertools.product(*FACTORS[2:]))


@pytest.fixture(scope="session")
def tree(tmp_path_factory) -> dict[str, Path]:
    """Every variant's generated files, written once per session (shared by the workers: read only)."""
    root = shared_folder(tmp_path_factory, "matrix", _write_variants)
    return {folder.name: folder for folder in sorted(root.iterdir())}


def _make_every_variant(sources: Path, root: Path) -> None:
    """Copy each variant of the matrix and run its Makefile with gcc and the strict flags; record how it went."""
    for name in sorted(MATRIX_NAMES):
        shutil.copytree(sources / name, root / name)

    def one(folder: Path) -> tuple[str, list[object]]:
        proc = subprocess.run(["make", "-s", "CC=gcc", "CFLAGS=" + " ".join(STRICT)], cwd=folder, capture_output=True, text=True)
        return folder.name, [proc.returncode, proc.stdout + proc.stderr]

    with ThreadPoolExecutor(max_workers=2) as pool:
        outcomes = dict(pool.map(one, sorted(p for p in root.iterdir() if p.is_dir())))
    (root / "make.json").write_text(json.dumps(outcomes))


@pytest.fixture(scope="session")
def made(tree, tmp_path_factory) -> tuple[Path, dict[str, list[object]]]:
    """Every variant of the matrix built by its own Makefile, once per session: the strict gcc
    compile of NAME.c and the example's build and link. (folder, {name: [make's exit code, output]})"""
    sources = next(iter(tree.values())).parent
    root = shared_folder(tmp_path_factory, "matrix-make", partial(_make_every_variant, sources))
    return root, json.loads((root / "make.json").read_text())


def _compile_all(tree: dict[str, Path], compiler: str, out: Path) -> None:
    def one(item):
        name, folder = item
        run([compiler, *STRICT, "-c", f"{name}.c", "-o", str(out / f"{name}.{compiler}.o")], cwd=folder)
        run([compiler, *STRICT, "-c", "example_main.c", "-o", str(out / f"{name}.example.{compiler}.o")], cwd=folder)

    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, sorted((name, folder) for name, folder in tree.items() if name in MATRIX_NAMES)))


def test_gcc_strict_c99(made):
    # The Makefile compiles NAME.c with CC=gcc and CFLAGS = the strict flags: exactly the
    # strict compile, so it is not run a second time.
    root, outcomes = made
    assert set(outcomes) == MATRIX_NAMES
    failed = {name: log for name, (code, log) in outcomes.items() if not (root / name / f"{name}.o").is_file()}
    assert not failed, failed


def test_clang_strict_c99(tree, tmp_path):
    if shutil.which("clang") is None:
        if os.environ.get("RFTC_REQUIRE_CLANG"):
            pytest.fail("RFTC_REQUIRE_CLANG is set but clang is not installed")
        pytest.skip("clang not installed (CI installs it and sets RFTC_REQUIRE_CLANG)")
    _compile_all(tree, "clang", tmp_path)


def test_header_compiles_as_cxx(tree, tmp_path):
    def one(item):
        name, folder = item
        probe = tmp_path / f"{name}.cpp"
        probe.write_text(f'#include "{name}.h"\nint main() {{ {name}_state s; (void)s; return {name.upper()}_NX > 0 ? 0 : 1; }}\n')
        run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-x", "c++", "-fsyntax-only", f"-I{folder}", str(probe)])

    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, sorted((name, folder) for name, folder in tree.items() if name in MATRIX_NAMES)))


def test_makefile_builds_and_the_example_tracks(made):
    root, outcomes = made
    failed = {name: log for name, (code, log) in outcomes.items() if code != 0}
    assert not failed, failed

    def one(name: str) -> None:
        out = run(["./example"], cwd=root / name)
        match = re.search(r"max \|y - r\| = (\S+), mean disturbance estimate (\S+) \(true 1.0\); faults (\d+)", out)
        assert match, out
        error = float(match[1])
        assert match[3] == "0" and error == error, f"{name}: {out}"
        # A smoke check that the example closes the loop: it tracks 0.1·sin(2πt) with loops
        # at only 10 and 40 rad/s and Ts = 1 ms, so the finite-time designs chatter; in
        # double with Euler every order stays within half the amplitude over the last
        # second (2.0e-2 at worst over all 192 variants when written). RK4 with y held and
        # float at n = 4 do worse and are only run here. Backward Euler in the current
        # order tracks at least as well (1.2e-2 at worst when written). The matrix holds
        # double with Euler or implicit at every n and at m = 1, 3 and 4.
        if name.endswith(("_double_euler", "_double_implicit")):
            assert error < 5e-2, f"{name}: {out}"

    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, sorted(outcomes)))


def test_cmake_builds_the_example(tree, tmp_path):
    if shutil.which("cmake") is None:
        pytest.fail("cmake is required to test the generated CMakeLists.txt")
    name = variant_name(*CMAKE_VARIANT)
    build = tmp_path / "build"
    flags = " ".join(f for f in STRICT if f != "-std=c99")
    run(["cmake", "-S", str(tree[name]), "-B", str(build), f"-DCMAKE_C_FLAGS={flags}", "-DCMAKE_BUILD_TYPE=Release"])
    run(["cmake", "--build", str(build)])
    assert (build / f"lib{name}.a").exists()
    out = run([str(build / f"{name}_example")])
    assert re.search(r"max \|y - r\| = \S+, .*faults 0", out), out


def test_pow_calls_are_one_plus_n_or_fewer(tree):
    for name, folder in tree.items():
        n, m, kind, scalar, scheme = re.fullmatch(r"t(\d)(\d)_(\w+?)_(\w+?)_(\w+)", name).groups()
        design = variant_design(int(n), int(m), kind, scalar, scheme)
        text = (folder / f"{name}.c").read_text()
        calls = call_sites(text, name, "pow")
        evaluations = {"euler": 1, "rk4": 4, "implicit": 0}[scheme]
        # pow appears once in the observer's right-hand side (evaluated 1 or 4 times) and
        # once per controller power; the linear design calls none. The implicit scheme has
        # no right-hand side to evaluate: its solve starts from one log and one exp.
        expected_text = 0 if kind == "lin" else int(scheme != "implicit") + int(n)
        assert calls == expected_text, name
        assert pow_calls_per_step(design) == (0 if kind == "lin" else evaluations + int(n))
        solves = int(scheme == "implicit" and kind == "ft")
        assert libm_calls_per_step(design) == {"pow": pow_calls_per_step(design), "log": solves, "exp": solves}
        assert call_sites(text, name, "log") == call_sites(text, name, "exp") == solves, name
        # the wrappers call libm at the generated type, each once
        fn = "powf(" if scalar == "float" else "pow("
        assert kind == "lin" or text.count(fn) == 1
        if scalar == "float":
            assert not re.search(r"\b(pow|fabs|copysign|log|exp)\(", text), name


def _compilers() -> list[str]:
    return ["gcc"] + (["clang"] if shutil.which("clang") else [])


#: Variants the slower checks below take: the matrix (every kind, scalar and scheme, every order).
SUBSET = MATRIX


def test_strict_flags_include_the_embedded_warning_set():
    # what embedded users compile with (issue 14): the matrix above builds under all of it
    for flag in ("-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Werror"):
        assert flag in STRICT


@pytest.mark.parametrize("target", ["fmu", "python", "cortex-m4f"])
def test_every_target_that_carries_c_compiles_with_the_strict_flags(tmp_path, target):
    from rftc.designer.codegen import generate_files
    from rftc.verification.harness.files import write_tree

    def one(v):
        design = variant_design(*v)
        folder = tmp_path / design.name
        write_tree(folder, generate_files(design, target=target))
        # startup.c is the Cortex-M4F's reset handler: test_target_cortex cross-compiles it
        sources = [p for p in folder.rglob("*.c") if p.name != "startup.c"]
        for cc in _compilers():
            run([cc, *STRICT, "-fsyntax-only", *{f"-I{p.parent}" for p in sources}, *map(str, sources)])

    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, SUBSET))


@pytest.mark.parametrize("override", ["float", "double", "long double"])
def test_the_real_override_builds_with_the_strict_flags(tree, override):
    # NAME_REAL is documented as the storage type: every variant, generated for the other
    # type, still compiles clean, controller and example, with gcc and clang
    def one(name: str) -> None:
        for cc in _compilers():
            run([cc, *STRICT, f"-D{name.upper()}_REAL={override}", "-fsyntax-only", f"{name}.c", "example_main.c"], cwd=tree[name])

    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(one, [variant_design(*v).name for v in SUBSET if v[3] != override]))


@pytest.mark.parametrize("override", ["double", "long double"])
def test_a_float_design_stored_wider_still_tracks(tree, tmp_path, override):
    name = "t23_ft_float_euler"
    folder = tmp_path / name
    shutil.copytree(tree[name], folder)
    # make hands CFLAGS to the shell: the quotes keep "long double" one word
    run(["make", "-s", "CC=gcc", "CFLAGS=" + " ".join([*STRICT, f"'-D{name.upper()}_REAL={override}'"])], cwd=folder)
    out = run(["./example"], cwd=folder)
    match = re.search(r"max \|y - r\| = (\S+), .*faults (\d+)", out)
    assert match and float(match[1]) < 5e-2 and match[2] == "0", out


def test_the_example_is_defined_behaviour_at_any_period(tmp_path):
    # Ts = 1e-300: 2 s would be 2e300 samples, and (long)2e300 is undefined (UBSan's
    # float-cast-overflow); the example caps the count before converting
    doc = minimal_doc(1, 1)
    doc["name"] = "tiny"
    doc["sampling"]["period"] = "1e-300"
    folder = write(derive(parse_spec(doc)), tmp_path / "tiny")
    flags = ["-fsanitize=undefined,float-cast-overflow", "-fno-sanitize-recover=all", "-g"]
    run(["gcc", *STRICT, *flags, "example_main.c", "tiny.c", "-o", "example", "-lm"], cwd=folder)
    out = run(["./example"], cwd=folder)
    assert "runtime error" not in out and out.startswith("tiny: 2000000 samples"), out


@pytest.mark.parametrize("scalar", ["double", "float"])
def test_tunable_c_builds_with_the_strict_flags_and_any_real(tmp_path, scalar):
    # codegen.tunable adds set functions and gains in the state: the same flags, the same
    # NAME_REAL promise, for the controller and the FMU wrapper around it
    from rftc.designer.codegen import generate_files
    from rftc.verification.harness.files import write_tree

    doc = example_doc()
    doc["name"] = f"tu_{scalar}"
    doc["codegen"] = {"scalar": scalar, "tunable": ["observer.bandwidth", "controller.bandwidth", "observer.kappa"]}
    doc["observer"]["innovation_limit"] = "0.5"
    design = derive(parse_spec(doc))
    for target in ("c99", "fmu"):
        folder = write_tree(tmp_path / target, generate_files(design, target=target))[0].parent
        sources = sorted(str(p) for p in folder.rglob("*.c"))
        for cc in _compilers():
            for real in ("", "float", "double", "long double"):
                override = [f"-D{design.name.upper()}_REAL={real}"] if real else []
                run([cc, *STRICT, *override, "-fsyntax-only", f"-I{folder}", f"-I{folder / 'sources'}", *sources])


#: libm's functions a controller's C could reference, at both precisions
_LIBM_NAMES = {f + suffix for f in ("pow", "exp2", "log2", "fabs", "copysign", "log", "exp", "sin", "cos") for suffix in ("", "f")}


@pytest.mark.parametrize("how", ["libm", "exp2log2"])
@pytest.mark.parametrize(
    "kind, scalar, scheme",
    [("ft", "double", "euler"), ("ft", "float", "rk4"), ("ft", "double", "implicit"), ("lin", "float", "euler"), ("tunable", "double", "rk4")],
)
def test_the_header_names_exactly_the_libm_functions_the_object_references(tmp_path, how, kind, scalar, scheme):
    # the second method: the symbols the compiled object leaves to libm (-fno-builtin keeps
    # gcc from open-coding fabs and copysign, so every call the C makes shows in nm -u)
    doc = example_doc() if kind == "tunable" else minimal_doc(2, 3)
    doc["codegen"] = {"scalar": scalar, "scheme": scheme, "pow": how}
    if kind == "tunable":
        doc["codegen"]["tunable"] = ["observer.bandwidth", "controller.bandwidth"]
    if kind == "lin":
        doc["controller"]["rho"] = 1
        doc["observer"]["iota"] = 0
    design = derive(parse_spec(doc))
    folder = write(design, tmp_path / "c")
    run(["gcc", "-std=c99", "-O0", "-fno-builtin", "-c", f"{design.name}.c", "-o", "c.o"], cwd=folder)
    referenced = set(run(["nm", "-u", "c.o"], cwd=folder).split()) & _LIBM_NAMES
    [named] = re.findall(r"\* functions \(([a-z0-9_, ]+)\) and literal suffixes", (folder / f"{design.name}.h").read_text())
    assert set(named.split(", ")) - {"none"} == referenced, named
    assert (named == "none") == (not referenced)
