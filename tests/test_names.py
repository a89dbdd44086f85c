"""Design names that would break the output are refused (exit 2, the rule named); names
next to each rule still generate C that builds with make and CMake."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from spec_docs import minimal_doc, write

from rftc.cli import main
from rftc.designer.errors import SpecError

# Each name broke something on the list (issue 14, item 5); the expected words name the rule.
BROKEN = [
    ("example_main", "writes example_main.c"),  # example_main.c would be the controller and the example
    ("startup", "writes startup.c"),  # the Cortex-M4F target's startup.c would be the controller
    ("paper_gpic", "must not end in _gpic"),  # the baseline of paper_gpic would be paper_gpic itself
    ("all", "CMake reserves"),
    ("clean", "CMake reserves"),
    ("help", "CMake reserves"),
    ("install", "CMake reserves"),
    ("test", "CMake reserves"),
    ("math", "<math.h>"),  # CMake puts the folder on the include path: math.h replaces <math.h>
    ("stdio", "<stdio.h>"),
    ("unistd", "<unistd.h>"),
    ("Paper", "lower-case"),  # Paper and paper share PAPER_H and every PAPER_* macro
    ("PAPER", "lower-case"),
    ("paper__x", "single underscores"),  # PAPER__X_N: C++ reserves names holding __
    ("paper_", "not ending in _"),  # PAPER__N
    # issue 27: names the C library reserves (sem_init of <semaphore.h>, mtx_init of <threads.h>, ...)
    ("sem", "C library reserves"),
    ("mtx", "C library reserves"),
    ("cnd", "C library reserves"),
    ("atomic", "C library reserves"),
    ("res", "C library reserves"),
    ("pthread_mutex", "C library reserves"),
    ("strain", "C library reserves"),  # str + a letter
    ("memo", "C library reserves"),
    ("island", "C library reserves"),
    ("torque", "C library reserves"),
    ("elbow", "C library reserves"),  # ELBOW_N: E + an upper-case letter, errno's macros
    ("e2", "C library reserves"),
    ("sigma", "C library reserves"),  # SIGMA_N: SIG + an upper-case letter
]


@pytest.mark.parametrize(("name", "rule"), BROKEN)
def test_names_that_break_the_output_exit_2_and_write_nothing(tmp_path, capsys, name, rule):
    doc = minimal_doc()
    doc["name"] = name
    out = tmp_path / "out"
    assert main(["generate", str(write(doc, tmp_path / "s.toml")), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rftc generate: name: ") and rule in err, err
    assert not out.exists()


def test_every_listed_reserved_name_is_refused():
    from rftc.designer.spec.names import CMAKE_RESERVED, SYSTEM_HEADERS, check_name

    for name in sorted(CMAKE_RESERVED | SYSTEM_HEADERS):
        with pytest.raises(SpecError, match=r"^name: "):
            check_name(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["x_example", "gpic", "mathx", "all2", "x_gpicx", "p9", "a_b_c", "str", "e_x", "res_x", "rest", "sema"])
def test_names_next_to_the_rules_build_with_make_and_cmake(tmp_path, name):
    doc = minimal_doc()
    doc["name"] = name
    out = tmp_path / "out"
    assert main(["generate", str(write(doc, tmp_path / "s.toml")), "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(["CMakeLists.txt", "Makefile", "example_main.c", f"{name}.c", f"{name}.h"])
    make = subprocess.run(["make", "-s"], cwd=out, capture_output=True, text=True)
    assert make.returncode == 0, make.stderr
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed: the make build passed, the CMake build was not tried")
    for cmd in (["cmake", "-S", ".", "-B", "build"], ["cmake", "--build", "build"]):
        done = subprocess.run(cmd, cwd=out, capture_output=True, text=True)
        assert done.returncode == 0 and "CMake Error" not in done.stderr, done.stderr


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.text(max_size=80))
def test_a_name_made_from_any_file_name_is_valid(text):
    from rftc.designer.spec.names import check_name, name_from

    name = name_from(text)
    assert check_name(name) == name
    assert name.isascii() and len(name) <= 40


@pytest.mark.parametrize(
    ("stem", "name"),
    [
        ("été", "d_ete"),  # ETE_N would be one of errno's reserved E... macros
        ("example", "d_example"),
        ("设计", "design"),
        ("a" * 60, "a" * 40),
        ("math", "math_design"),
        ("x_gpic", "x_gpic_design"),
        ("My-Design", "my_design"),
        ("2fast", "d_2fast"),
    ],
)
def test_rftc_new_derives_a_name_the_user_never_has_to_fix(tmp_path, capsys, stem, name):
    path = tmp_path / f"{stem}.toml"
    assert main(["new", str(path)]) == 0, capsys.readouterr().err
    assert f'name = "{name}"' in path.read_text(encoding="utf-8")
    assert main(["design", str(path)]) == 0


@pytest.mark.parametrize("name", ["sem", "mtx", "cnd", "atomic", "res", "pthread_mutex"])
def test_a_reserved_name_really_breaks_the_header_beside_the_c_library(tmp_path, name):
    """The rule is not a guess: each refused name's header, generated anyway (under another
    name, then renamed), fails to compile beside one of the C library's headers."""
    from rftc.designer.design import derive
    from rftc.designer.spec.model import parse_spec
    from rftc.designer.spec.names import _RESERVED_PREFIX
    from rftc.pipeline import generate

    doc = minimal_doc()
    doc["name"] = "placeholder"
    header = generate(derive(parse_spec(doc)), "c99")["placeholder.h"]
    text = header if isinstance(header, str) else header.decode()
    (tmp_path / f"{name}.h").write_text(text.replace("placeholder", name).replace("PLACEHOLDER", name.upper()))
    broken = []
    for system in ["semaphore.h", "threads.h", "stdatomic.h", "resolv.h", "pthread.h"]:
        src = tmp_path / "t.c"
        src.write_text(f'#define _GNU_SOURCE\n#include <{system}>\n#include "{name}.h"\nint main(void) {{ return 0; }}\n')
        done = subprocess.run(["cc", "-std=c11", "-c", str(src), "-o", str(tmp_path / "t.o")], capture_output=True, text=True)
        broken.append(done.returncode != 0)
    assert any(broken), name
    assert _RESERVED_PREFIX.match(name + "_")


def test_no_target_writes_a_file_a_valid_name_could_collide_with():
    """OTHER_FILES must hold the stem of every fixed file a target writes beside NAME.*."""
    from rftc.designer.spec.names import OTHER_FILES
    from rftc.designer.targets import get_target, target_names

    for target in map(get_target, target_names()):
        named = [out for _, out in target.artifacts if "{name}" in out]
        suffixes = {out.replace("{name}", "") for out in named}
        for _, out in target.artifacts:
            for suffix in suffixes:
                if "{name}" not in out and out.endswith(suffix):
                    assert out[: -len(suffix)] in OTHER_FILES, f"a design named {out[: -len(suffix)]} would overwrite {out}"
