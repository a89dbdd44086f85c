"""Attack rounds on issue 27's fixes: process-level cases against the rftc CLI and API.

Run: python bench/attack_round.py [--jobs J] [--quick] [--round 1|2|all]

Round 1 (141 cases, the first session's): names, numbers, FIFOs, sweep options, resume,
builds. Round 2 (generated, this session's): ``rftc new`` for every order pair, every
spec key of the three bundled examples set to garbage and to boundary values, every
target and override of ``generate``, ``-o`` paths, the ``--vary``/``tune`` option
grammar, ``verify --c-dir`` with broken C, the Python API and the Python target with bad
arguments, short builds and reports of every bundled example.

Each case runs ``rftc`` as a separate process (a fresh interpreter, as a user would) in a
temporary folder, with a time limit, and is classed by what came back against what the
README promises for it: ``ok`` (the expected exit code), ``exit 3`` (an internal error),
``hang`` (the time limit passed), ``crash`` (killed by a signal, or a traceback on
stderr), ``wrong 0`` (exit 0 where the input should have been refused, or a resumed
sweep that reports another plan's rows), ``other`` (another exit code). Prints one line
per case that is not ``ok`` and a table of counts. ``--quick`` leaves out the three whole
builds and the 120 s compile-limit case.

The cases are written from the issue's list and from the rules in docs/limits.md, not
from the code that implements them; about half are next to a rule (a valid neighbour
must still pass).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper-manipulator.toml"
CHAIN = ROOT / "examples" / "chain-n3m2.toml"
ARM = ROOT / "examples" / "two-link-arm.toml"
RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]
#: a case whose argv starts with this runs ``python -c CODE`` instead of rftc
PYTHON = "<python>"
#: the driver of the API cases: exit 0 when the call returns, 2 when it raises one of the
#: documented errors (SpecError, CheckFailed, TypeError, ValueError: a message for the
#: user), 3 (printed as the exception) for anything else: an internal error
API_DRIVER = """
import sys, traceback
import rftc
try:
    exec(sys.argv[1])
except (rftc.SpecError, rftc.CheckFailed, TypeError, ValueError) as exc:
    print(type(exc).__name__, exc, file=sys.stderr); sys.exit(2)
except BaseException as exc:
    print("internal error:", type(exc).__name__, exc, file=sys.stderr); sys.exit(3)
"""


@dataclasses.dataclass
class Case:
    label: str
    argv: list[str]
    expect: tuple[int, ...]
    setup: Callable[[Path], None] | None = None
    timeout: float = 120
    close_stdout: bool = False
    check: Callable[[Path, subprocess.CompletedProcess[str]], str | None] | None = None  # a wrong result despite the exit code


def spec_with(folder: Path, source: Path = PAPER, name: str = "s.toml", **tables: dict) -> Path:
    doc = tomllib.loads(source.read_text())
    for table, values in tables.items():
        if table == "top":
            doc.update(values)
        else:
            doc.setdefault(table, {}).update(values)
    path = folder / name
    path.write_text(tomli_w.dumps(doc))
    return path


def run_case(case: Case, base: Path) -> tuple[str, str]:
    folder = Path(tempfile.mkdtemp(dir=base))
    if case.setup:
        case.setup(folder)
    argv = [a.replace("{tmp}", str(folder)) for a in case.argv]
    env = {**os.environ, "RFTC_WORKERS": "1"}
    start = time.monotonic()
    command = [sys.executable, "-c", API_DRIVER, *argv[1:]] if argv and argv[0] == PYTHON else [*RFTC, *argv]
    try:
        done = subprocess.run(
            command,
            cwd=folder,
            capture_output=not case.close_stdout,
            stderr=subprocess.PIPE if case.close_stdout else None,
            text=True,
            timeout=case.timeout,
            env=env,
            preexec_fn=(lambda: os.close(1)) if case.close_stdout else None,
        )
    except subprocess.TimeoutExpired:
        return "hang", f"no answer within {case.timeout:g} s"
    except (OSError, ValueError) as exc:  # the case cannot be run (an argument over the kernel's limit, a NUL)
        return "other", f"not run: {exc}"
    seconds = time.monotonic() - start
    err = (done.stderr or "").strip()
    if done.returncode < 0:
        return "crash", f"signal {-done.returncode}"
    if "Traceback" in err:
        return "crash", err.splitlines()[-1]
    if done.returncode == 3:
        return "exit 3", err.splitlines()[-1][:300] if err else ""
    if case.check:
        wrong = case.check(folder, done)
        if wrong:
            return ("wrong 0" if done.returncode == 0 else "other"), wrong
    if done.returncode in case.expect:
        return "ok", f"{seconds:.1f} s"
    if done.returncode == 0:
        return "wrong 0", f"exit 0, expected {case.expect}"
    return "other", f"exit {done.returncode}, expected {case.expect}: {err.splitlines()[-1] if err else ''}"


# ---- servers for --scheduler (loopback only) ------------------------------------------


def server(reply: bytes) -> int:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    held = []

    def serve() -> None:
        while True:
            conn, _ = sock.accept()
            held.append(conn)
            if reply:
                conn.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    return sock.getsockname()[1]


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---- the cases -------------------------------------------------------------------------


def name_cases() -> list[Case]:
    refused = [
        "sem",
        "mtx",
        "cnd",
        "atomic",
        "res",
        "pthread_mutex",
        "pthread_cond",
        "thrd",
        "tss",
        "strx",
        "memo",
        "island",
        "torque",
        "elbow",
        "e9",
        "sigma",
        "fe_x",
        "lc_all",
        "mq_x",
        "posix_x",
        "sched_x",
        "timer_x",
        "clock_x",
        "stdc_x",
        "aio_x",
        "wcsx",
    ]
    allowed = ["str", "e_x", "res_x", "rest", "sema", "paper", "chain", "arm", "design", "x_example", "mtx2"]
    cases = []
    for name, expect in [(n, (2,)) for n in refused] + [(n, (0,)) for n in allowed]:
        cases.append(Case(f"name {name}", ["design", "s.toml"], (expect[0],), setup=lambda f, n=name: spec_with(f, top={"name": n})))
    return cases


def number_cases() -> list[Case]:
    bad = ["١٢٠", "１２０", "1２0", "\u00a0120", "120\u3000", "1 20", "12\u20090", "1e٣"]
    cases = [
        Case(
            f"bandwidth {v!r}", ["design", "s.toml"], (2,), setup=lambda f, v=v: spec_with(f, observer={"poles": {"bandwidth": v, "damping": 1, "kappa": 120}})
        )
        for v in bad
    ]
    cases += [
        Case(f"period {v!r}", ["design", "s.toml"], (2,), setup=lambda f, v=v: spec_with(f, sampling={"period": v})) for v in ["1e-٤", "１e-4", "1e-4\u00a0"]
    ]
    cases += [
        Case(f"iota {v!r}", ["design", "s.toml"], (2,), setup=lambda f, v=v: spec_with(f, observer={"iota": v})) for v in ["-2/１５", "-2 /15", "-2/15\u2028"]
    ]
    # neighbours that must still pass
    cases += [
        Case(
            f"bandwidth {v!r} (valid)",
            ["design", "s.toml"],
            (0,),
            setup=lambda f, v=v: spec_with(f, observer={"poles": {"bandwidth": v, "damping": 1, "kappa": 120}}),
        )
        for v in [" 120 ", "120", "1.2e2", "\t120"]
    ]
    return cases


def fifo_cases() -> list[Case]:
    def fifo(path: str) -> Callable[[Path], None]:
        def make(f: Path) -> None:
            (f / path).parent.mkdir(parents=True, exist_ok=True)
            os.mkfifo(f / path)

        return make

    cases = [
        Case(f"FIFO spec: {cmd}", [cmd, "spec.toml", *extra], (2,), setup=fifo("spec.toml"), timeout=60)
        for cmd, extra in [
            ("design", []),
            ("generate", ["-o", "out"]),
            ("verify", []),
            ("build", ["-o", "out"]),
            ("sweep", ["--vary", "rig.duration=1", "-o", "out"]),
        ]
    ]
    for name in ["Makefile", "paper.c", "paper.h", "CMakeLists.txt", "example_main.c"]:
        cases.append(Case(f"FIFO out/{name}", ["generate", str(PAPER), "-o", "out"], (2,), setup=fifo(f"out/{name}"), timeout=60))
    cases.append(Case("FIFO out/Makefile --force", ["generate", str(PAPER), "-o", "out", "--force"], (0,), setup=fifo("out/Makefile"), timeout=60))
    cases.append(Case("FIFO as rftc new PATH", ["new", "x.toml"], (2,), setup=fifo("x.toml"), timeout=60))
    return cases


def misc_cases() -> list[Case]:
    return [
        Case("new 300-char name", ["new", "a" * 300 + ".toml"], (2,)),
        Case("new 251-char name", ["new", "a" * 251 + ".toml"], (2,)),
        Case("new 200-char name", ["new", "a" * 200 + ".toml"], (0,)),
        Case("new in a missing folder", ["new", "nope/x.toml"], (2,)),
        Case("design >&-", ["design", str(PAPER)], (2,), close_stdout=True),
        Case("design --json >&-", ["design", str(PAPER), "--json"], (2,), close_stdout=True),
        Case("generate >&-", ["generate", str(PAPER), "-o", "out"], (2,), close_stdout=True),
        Case("verify --c-dir a file", ["verify", str(PAPER), "--c-dir", str(PAPER)], (2,)),
        Case("verify --c-dir missing", ["verify", str(PAPER), "--c-dir", "nope"], (2,)),
        Case("verify --c-dir empty", ["verify", str(PAPER), "--c-dir", "."], (2,)),
        Case("verify --time-limit nan", ["verify", str(PAPER), "--time-limit", "nan"], (2,)),
        Case("verify --time-limit -1", ["verify", str(PAPER), "--time-limit", "-1"], (2,)),
    ]


def sweep_option_cases() -> list[Case]:
    base = ["sweep", str(PAPER), "--vary", "rig.duration=1", "-o", "out"]
    cases = []
    for option, value in [
        ("--seed", "-1"),
        ("--seed", str(-(2**70))),
        ("--seed", str(2**64)),
        ("--realisations", "0"),
        ("--realisations", "1000000000"),
        ("--realisations", "10000000"),
        ("--realisations", "1e9"),
        ("--batch", "0"),
        ("--batch", "-5"),
        ("--workers", "0"),
        ("--workers", "100000"),
        ("--samples", "-1"),
    ]:
        cases.append(
            Case(f"sweep {option} {value}", [*base, option, value], (2,), timeout=60, check=lambda f, d: "out/ written" if (f / "out").exists() else None)
        )
    cases.append(
        Case(
            "sweep 1000 points × 1001 realisations",
            ["sweep", str(PAPER), "--vary", "rig.duration=lin:1:2:1000", "--realisations", "1001", "-o", "out"],
            (2,),
            timeout=120,
        )
    )
    for address in [
        "tcp://127.0.0.1:99999",
        "tcp://",
        "http://127.0.0.1:8786",
        "tls://127.0.0.1:8786",
        "inproc://x",
        "",
        "tcp://127.0.0.1:0",
        "ucx://127.0.0.1:8786",
        "tcp://[::1:8786",
        "tcp://127.0.0.1:8786/x",
    ]:
        cases.append(Case(f"--scheduler {address!r}", [*base, "--scheduler", address], (2,), timeout=60))
    cases.append(Case("--scheduler closed port", [*base, "--scheduler", f"tcp://127.0.0.1:{closed_port()}"], (2,), timeout=60))
    cases.append(Case("--scheduler silent server", [*base, "--scheduler", f"tcp://127.0.0.1:{server(b'')}"], (2,), timeout=60))
    cases.append(Case("--scheduler garbage server", [*base, "--scheduler", f"tcp://127.0.0.1:{server(os.urandom(64))}"], (2,), timeout=60))
    cases.append(Case("--scheduler HTTP server", [*base, "--scheduler", f"tcp://127.0.0.1:{server(b'HTTP/1.1 200 OK' + bytes(16))}"], (2,), timeout=60))
    cases.append(
        Case("--scheduler 3 EiB claim", [*base, "--scheduler", f"tcp://127.0.0.1:{server((3 << 60).to_bytes(8, 'little') + bytes(8))}"], (2,), timeout=60)
    )
    return cases


SWEEP = ["--set", "rig.sensor.kind=encoder", "--set", "rig.duration=1", "--realisations", "2", "--workers", "1"]


def make_finished_sweep(base: Path) -> Path:
    out = base / "finished"
    argv = ["sweep", str(PAPER), "--vary", "rig.sensor.bits=12,14", "--vary", 'observer.iota="-2/15"', *SWEEP, "-o", str(out)]
    done = subprocess.run([*RFTC, *argv], capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise SystemExit(f"the sweep to resume from failed: {done.stderr}")
    return out


def resume_cases(finished: Path) -> list[Case]:
    lines = (finished / "runs.csv").read_text().splitlines(keepends=True)
    argv = ["sweep", str(PAPER), "--vary", "rig.sensor.bits=12,14", "--vary", 'observer.iota="-2/15"', *SWEEP, "--resume", "-o", "out"]

    def damaged(text: str | bytes | None = None, plan: str | None = None, runs_kind: str = "file") -> Callable[[Path], None]:
        def make(f: Path) -> None:
            shutil.copytree(finished, f / "out")
            runs = f / "out" / "runs.csv"
            if plan is not None:
                (f / "out" / "sweep.json").write_text(plan)
            if runs_kind != "file":
                runs.unlink()
                {"folder": runs.mkdir, "fifo": lambda: os.mkfifo(runs), "device": lambda: runs.symlink_to("/dev/zero")}[runs_kind]()
            elif isinstance(text, bytes):
                runs.write_bytes(text)
            elif text is not None:
                runs.write_text(text)
            if runs.is_file():
                shutil.copyfile(runs, f / "runs.before")

        return make

    def unchanged(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        """A refused resume leaves runs.csv byte for byte as it was."""
        runs, before = f / "out" / "runs.csv", f / "runs.before"
        if done.returncode == 2 and before.is_file() and runs.read_bytes() != before.read_bytes():
            return "a refused resume changed runs.csv"
        return None

    other_plan = json.loads((finished / "sweep.json").read_text())
    other_plan["plan"]["vary"] = ["rig.sensor.bits=16,18", 'observer.iota="-2/15"']
    head, row = lines[0], lines[1]
    cells = row.rstrip("\n").split(",")

    def with_cell(i: int, value: str) -> str:
        return head + ",".join(cells[:i] + [value] + cells[i + 1 :]) + "\n"

    cases = [
        Case("resume: complete", argv, (0,), setup=damaged(), check=lambda f, d: None if "0 to do" in d.stderr else "did not find its rows"),
        Case("resume: cut last line", argv, (0,), setup=damaged("".join(lines)[:-10])),
        Case("resume: another plan's runs", [a.replace("12,14", "16,18") for a in argv], (2,), setup=damaged(plan=json.dumps(other_plan))),
        Case("resume: a row twice", argv, (2,), setup=damaged("".join(lines) + row)),
        Case("resume: realisation 2 of 2", argv, (2,), setup=damaged(with_cell(3, "2"))),
        Case("resume: realisation -1", argv, (2,), setup=damaged(with_cell(3, "-1"))),
        Case("resume: point 2 of 2", argv, (2,), setup=damaged(with_cell(0, "2"))),
        Case("resume: point 1.5", argv, (2,), setup=damaged(with_cell(0, "1.5"))),
        Case("resume: point nan", argv, (2,), setup=damaged(with_cell(0, "nan"))),
        Case("resume: realisation 1e0", argv, (2,), setup=damaged(with_cell(3, "1e0"))),
        Case("resume: bits 16 in a 12 row", argv, (2,), setup=damaged(with_cell(1, "16"))),
        Case("resume: iota changed", argv, (2,), setup=damaged(with_cell(2, "-2/25"))),
        Case("resume: seed changed", argv, (2,), setup=damaged(with_cell(4, "1"))),
        Case("resume: stable = yes", argv, (2,), setup=damaged(with_cell(cells.index("true"), "yes"))),
        Case("resume: peak_error = abc", argv, (2,), setup=damaged(with_cell(9, "abc"))),
        Case("resume: short row", argv, (2,), setup=damaged(head + "0,12\n")),
        Case("resume: long row", argv, (2,), setup=damaged(head + row.rstrip("\n") + ",x\n")),
        Case("resume: NUL in point", argv, (2,), setup=damaged(head + "0\x00" + row[1:])),
        Case("resume: 140 KiB field", argv, (2,), setup=damaged(head + "0," + "9" * 140_000 + "\n")),
        Case("resume: binary", argv, (2,), setup=damaged(head.encode() + os.urandom(300))),
        Case("resume: other header", argv, (2,), setup=damaged("a,b,c\n" + row)),
        Case("resume: only a header", argv, (0,), setup=damaged(head)),
        Case("resume: empty runs.csv", argv, (0,), setup=damaged("")),
        Case("resume: runs.csv a folder", argv, (2,), setup=damaged(runs_kind="folder")),
        Case("resume: runs.csv a FIFO", argv, (2,), setup=damaged(runs_kind="fifo"), timeout=60),
        Case("resume: runs.csv /dev/zero", argv, (2,), setup=damaged(runs_kind="device"), timeout=60),
        Case("resume: sweep.json []", argv, (2,), setup=damaged(plan="[]")),
        Case("resume: sweep.json null", argv, (2,), setup=damaged(plan="null")),
        Case("resume: sweep.json {plan: null}", argv, (2,), setup=damaged(plan='{"plan": null}')),
        Case("resume: sweep.json binary", argv, (2,), setup=damaged(plan="\x00\xff")),
    ]
    for c in cases:
        c.check = c.check or unchanged
    return cases


def build_cases() -> list[Case]:
    def results_ok(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        results = f / "out" / "results.json"
        if not results.is_file():
            return "no results.json"
        failed = [c["check"] for c in json.loads(results.read_text())["verification"] if not c["passed"] and not c["info"]]
        return f"failed checks with exit 0: {failed}" if failed and done.returncode == 0 else None

    def diverged_written(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        return None if (f / "out" / "report.html").is_file() else "no report written"

    return [
        Case(
            "build implicit",
            ["build", "s.toml", "-o", "out", "--sensor-realisations", "0"],
            (0,),
            setup=lambda f: spec_with(f, codegen={"scheme": "implicit"}),
            timeout=900,
            check=results_ok,
        ),
        Case(
            "build chain implicit float",
            ["build", "s.toml", "-o", "out", "--sensor-realisations", "0"],
            (0,),
            setup=lambda f: spec_with(f, CHAIN, codegen={"scheme": "implicit", "scalar": "float"}),
            timeout=900,
            check=results_ok,
        ),
        Case(
            "build inertia_ratio 3 (diverges)",
            ["build", "s.toml", "-o", "out", "--sensor-realisations", "2"],
            (1,),
            setup=lambda f: spec_with(f, rig={"inertia_ratio": "3"}),
            timeout=900,
            check=diverged_written,
        ),
    ]


def compile_limit_case() -> Case:
    def setup(f: Path) -> None:
        subprocess.run([*RFTC, "generate", str(PAPER), "-o", str(f / "c")], check=True, capture_output=True)
        os.mkfifo(f / "c" / "fifo.h")
        source = f / "c" / "paper.c"
        source.write_text('#include "fifo.h"\n' + source.read_text())

    return Case("verify --c-dir with #include FIFO", ["verify", str(PAPER), "--c-dir", "c"], (1,), setup=setup, timeout=400)


# ---- round 2: generated cases ------------------------------------------------------------


def spec_set(folder: Path, source: Path, changes: dict[str, object], name: str = "s.toml") -> Path:
    """``source`` with each dotted key of ``changes`` set (a missing table is created; a
    number part indexes an array; the value ``DELETE`` removes the key)."""
    doc = tomllib.loads(source.read_text())
    for dotted, value in changes.items():
        parts = dotted.split(".")
        node: object = doc
        for part in parts[:-1]:
            if isinstance(node, list):
                node = node[int(part)]
            else:
                assert isinstance(node, dict)
                node = node.setdefault(part, {})
        last = parts[-1]
        if isinstance(node, list):
            node[int(last)] = value
        elif value is DELETE:
            assert isinstance(node, dict)
            node.pop(last, None)
        else:
            assert isinstance(node, dict)
            node[last] = value
    path = folder / name
    path.write_text(tomli_w.dumps(doc))
    return path


DELETE = object()


def rftc_ok(argv: list[str], cwd: Path, timeout: float = 300) -> str | None:
    """None when ``rftc ARGV`` exits 0, else why not (for a check of a follow-up)."""
    try:
        done = subprocess.run([*RFTC, *argv], cwd=cwd, capture_output=True, text=True, timeout=timeout, env={**os.environ, "RFTC_WORKERS": "1"})
    except subprocess.TimeoutExpired:
        return f"rftc {argv[0]} hung"
    if done.returncode != 0:
        return f"rftc {' '.join(argv[:1])} exit {done.returncode}: {(done.stderr.strip().splitlines() or [''])[-1][:200]}"
    return None


def new_cases() -> list[Case]:
    """``rftc new --order N --disturbance-order M``: 1..4 each must write a spec that
    designs and generates (issue 25 item 5); anything else is exit 2 naming a valid value."""

    def designs(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        if done.returncode != 0:
            return (
                None
                if "1 to 4" in done.stderr or "invalid int value" in done.stderr  # argparse's own line for a non-integer
                else f"the error names no valid value: {done.stderr.strip()[:200]}"
            )
        return rftc_ok(["design", "x.toml"], f) or rftc_ok(["generate", "x.toml", "-o", "c"], f)

    values = ["0", "1", "2", "3", "4", "5", "-1", "x", ""]
    cases = []
    for n in values:
        for m in values:
            valid = n in "1234" and m in "1234" and n and m
            cases.append(
                Case(
                    f"new --order {n!r} --disturbance-order {m!r}",
                    ["new", "x.toml", "--order", n, "--disturbance-order", m],
                    (0,) if valid else (2,),
                    check=designs,
                )
            )
    return cases


#: values no numeric spec key may take (exit 2), and values at its edges (0, 1 or 2: any
#: answer but an internal error, a hang or a crash)
GARBAGE = ["abc", "1/0", "nan", "inf", "-inf", True, [], {}, "", "1e400", "1e-400", "0x10", "1_0", "½", "1e", "--1", 10**301]
EDGES = [0, -1, "1e-300", "1e300", "-1e300", 10**30, "1/3", "-0", 1e-320, 2**63, 3]


def spec_key_cases() -> list[Case]:
    keys = {
        PAPER: [
            "plant.order",
            "plant.input_gain",
            "disturbance.order",
            "controller.rho",
            "controller.poles.bandwidth",
            "controller.poles.damping",
            "controller.u_min",
            "controller.u_max",
            "observer.iota",
            "observer.poles.bandwidth",
            "observer.poles.kappa",
            "observer.innovation_limit",
            "observer.max_rejects",
            "sampling.period",
            "rig.duration",
            "rig.inertia_ratio",
            "rig.reference.amplitude_deg",
            "rig.reference.frequency",
            "rig.load.torque",
            "rig.load.start",
            "rig.sensor.bits",
            "rig.disturbance.0.frequency",
        ],
        CHAIN: ["plant.order", "controller.rho", "observer.iota", "sampling.period", "rig.duration"],
        ARM: ["plant.joints", "plant.inertia", "observer.iota", "rig.gravity", "rig.joints.0.mass", "rig.joints.1.length", "rig.duration"],
    }
    cases = []
    i = 0
    for source, names in keys.items():
        for key in names:
            # 7 garbage values and 4 edges per key, rotating through the lists (every value
            # is tried on several keys; all of them on none, to keep the round cheap)
            i += 1
            for value in [GARBAGE[(5 * i + j) % len(GARBAGE)] for j in range(7)]:
                if key == "rig.sensor.bits":  # needs an encoder
                    changes = {"rig.sensor": {"kind": "encoder", "bits": value}}
                else:
                    changes = {key: value}
                cases.append(Case(f"{source.stem}: {key} = {value!r:.40}", ["design", "s.toml"], (2,), setup=lambda f, s=source, c=changes: spec_set(f, s, c)))
            for value in [EDGES[(3 * i + j) % len(EDGES)] for j in range(4)]:
                changes = {"rig.sensor": {"kind": "encoder", "bits": value}} if key == "rig.sensor.bits" else {key: value}
                cases.append(
                    Case(
                        f"{source.stem}: {key} = {value!r:.40} (edge)", ["design", "s.toml"], (0, 1, 2), setup=lambda f, s=source, c=changes: spec_set(f, s, c)
                    )
                )
    # unknown keys and tables anywhere, and a missing required key
    for source in (PAPER, ARM):
        for key in ["plant.orderr", "observer.poles.bandwith", "rig.sensor.bitz", "codegen.targett", "zzz", "rig.reference.phase", "joint.5.observer.iota"]:
            cases.append(Case(f"{source.stem}: unknown {key}", ["design", "s.toml"], (2,), setup=lambda f, s=source, k=key: spec_set(f, s, {k: 1})))
        for key in ["name", "plant.order", "observer.iota", "sampling.period", "controller.poles", "observer"]:
            cases.append(Case(f"{source.stem}: no {key}", ["design", "s.toml"], (2,), setup=lambda f, s=source, k=key: spec_set(f, s, {k: DELETE})))
    return cases


def verify_edge_cases() -> list[Case]:
    """Spec values design takes that only the rig's run can judge: verify must answer 0, 1
    or 2 within its bounds, never 3."""
    edges = [
        (PAPER, {"rig.inertia_ratio": "3"}, (1,)),
        (PAPER, {"rig.inertia_ratio": "1e-3"}, (0, 1)),
        (PAPER, {"rig.duration": "0.01"}, (0, 1, 2)),
        (PAPER, {"rig.reference.amplitude_deg": 0}, (0, 1)),
        (PAPER, {"rig.reference.frequency": 0}, (0, 1)),
        (PAPER, {"rig.reference.amplitude_deg": "1e6"}, (0, 1)),
        (PAPER, {"plant.order": 3}, (2,)),
        (PAPER, {"controller.u_max": "1e-9", "controller.u_min": "-1e-9"}, (0, 1)),
        (PAPER, {"observer.innovation_limit": "1e-9"}, (1,)),
        (PAPER, {"observer.innovation_limit": False}, (0,)),
        (PAPER, {"sampling.period": "1e-2"}, (0, 1)),
        (PAPER, {"rig.sensor": {"kind": "encoder", "bits": 2}}, (0, 1)),
        (PAPER, {"codegen.scheme": "implicit", "codegen.scalar": "float"}, (0,)),
        (CHAIN, {"rig.kind": "chain", "rig.duration": 1}, (0,)),
        (ARM, {"rig.duration": 1, "rig.inertia_ratio": "3"}, (0, 1)),
    ]
    return [
        Case(f"verify {src.stem} {ch}", ["verify", "s.toml"], expect, setup=lambda f, s=src, c=ch: spec_set(f, s, c), timeout=600) for src, ch, expect in edges
    ]


def generate_cases() -> list[Case]:
    def compiles(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        if done.returncode != 0:
            return None
        if list((f / "out").glob("*.fmu")):  # the FMU target writes one archive
            return None
        sources = sorted((f / "out").rglob("*.c"))
        if not sources:
            return "exit 0 and no C written"
        c = [p for p in sources if p.name not in ("example_main.c",) and "startup" not in p.name]
        cc = subprocess.run(["gcc", "-std=c99", "-fsyntax-only", f"-I{f / 'out'}", *map(str, c[:1])], capture_output=True, text=True)
        return None if cc.returncode == 0 else f"generated C does not compile: {cc.stderr.strip().splitlines()[0][:200]}"

    cases = []
    for source in (PAPER, CHAIN, ARM):
        for target in ["c99", "python", "fmu", "cortex-m4f", "cortex-m7", "x", "", "C99", "c99 "]:
            for extra in [[], ["--linear"], ["--scalar", "float"], ["--scheme", "rk4"], ["--scheme", "implicit"]][
                : 5 if target in ("c99", "python", "fmu", "cortex-m4f", "cortex-m7") else 1
            ]:
                valid_target = target in ("c99", "python", "fmu", "cortex-m4f", "cortex-m7")
                expect: tuple[int, ...] = (0, 2) if source == ARM else (0,)  # the arm: some targets and the implicit scheme are single-joint
                if not valid_target:
                    expect = (2,)
                cases.append(
                    Case(
                        f"generate {source.stem} --target {target!r} {' '.join(extra)}",
                        ["generate", str(source), "-o", "out", "--target", target, *extra],
                        expect,
                        check=compiles,
                    )
                )
        for bad in [["--scalar", "half"], ["--scheme", "rk5"], ["-o"], []]:
            cases.append(Case(f"generate {source.stem} {bad}", ["generate", str(source), *([] if bad == ["-o"] or bad == [] else ["-o", "out"]), *bad], (2,)))
    return cases


def output_cases() -> list[Case]:
    def ro(f: Path) -> None:
        (f / "ro").mkdir()
        (f / "ro").chmod(0o500)

    def foreign(f: Path) -> None:
        (f / "out").mkdir()
        (f / "out" / "Makefile").write_text("all:\n")

    def loop(f: Path) -> None:
        (f / "a").symlink_to(f / "b")
        (f / "b").symlink_to(f / "a")

    def afile(f: Path) -> None:
        (f / "out").write_text("x")

    places: list[tuple[str, Callable[[Path], None] | None, str]] = [
        ("a file", afile, "out"),
        ("/dev/null", None, "/dev/null"),
        ("/proc/version/x", None, "/proc/version/x"),
        ("empty", None, ""),
        ("read-only folder", ro, "ro/out"),
        ("symlink loop", loop, "a/out"),
        ("foreign Makefile", foreign, "out"),
        ("newline in name", None, "o\nut"),
        ("4096-char path", None, "d/" * 2100),
    ]
    commands = {
        "generate": lambda o: ["generate", str(PAPER), "-o", o],
        "build": lambda o: ["build", str(PAPER), "-o", o, "--sensor-realisations", "0", "--no-traces"],
        "report": lambda o: ["report", str(PAPER), "-o", o, "--sensor-realisations", "0", "--no-traces"],
        "sweep": lambda o: ["sweep", str(PAPER), "--vary", "rig.duration=1", "-o", o],
        "tune": lambda o: ["tune", str(PAPER), "--sensor", "ideal", "--budget", "1", "-o", o],
    }
    cases = []
    for label, setup, where in places:
        for command, argv in commands.items():
            # "newline in name" is a legal folder: generate writes it (0); the long builds would run, so they are not tried there
            if label == "newline in name" and command != "generate":
                continue
            if label == "foreign Makefile" and command != "generate":
                continue  # only generate writes a Makefile into -o (build's C is in -o/c)
            if label == "read-only folder" and os.geteuid() == 0:
                continue  # root writes there anyway
            expect = (0,) if label == "newline in name" else (2,)
            cases.append(Case(f"{command} -o {label}", argv(where), expect, setup=setup, timeout=120))
    for label, setup, path in [
        ("a folder", lambda f: (f / "x.toml").mkdir(), "x.toml"),
        ("/dev/full", None, "/dev/full"),
        *([] if os.geteuid() == 0 else [("read-only folder", ro, "ro/x.toml")]),  # root writes there anyway
        ("existing", lambda f: (f / "x.toml").write_text("a"), "x.toml"),
    ]:
        cases.append(Case(f"new {label}", ["new", path], (2,), setup=setup))
    return cases


def option_grammar_cases() -> list[Case]:
    base = ["sweep", str(PAPER), "-o", "out"]
    bad_vary = [
        "x",
        "observer.iota",
        "observer.iota=",
        "=1,2",
        "observer.iota=lin:1:2",
        "rig.duration=lin:1:2:1",
        "rig.duration=lin:1:2:0",
        "rig.duration=lin:1:2:-3",
        "rig.duration=lin:1:2:1e3",
        "rig.duration=log:-1:1:3",
        "rig.duration=log:0:1:3",
        "rig.duration=uniform:2:1",
        "rig.duration=uniform:1:nan",
        "rig.sensor.bits=int:1.5:3",
        "rig.sensor.bits=int:3:1",
        "nope.key=1,2",
        "variant=xxx",
        "gain_factor=-1",
        "gain_factor=nan",
        "gain_factor=inf",
        "rig.duration=1,,2",
        "rig.duration=lin:1:2:3:4",
        "observer.iota+nope=1,2",
        "observer.iota+observer.iota=1,2",
        "plant.order=1,2",
    ]
    cases = [Case(f"sweep --vary {v[:50]!r}", [*base, "--vary", v], (2,), timeout=120) for v in bad_vary]
    # 60,000 points (120 KB, under Linux's 128 KiB for one argument) × 17 realisations: over
    # the 1,000,000 runs bound (60,000 points alone is a legal sweep, hours of work)
    cases.append(
        Case("sweep 60000 listed points × 17", [*base, "--vary", "rig.duration=" + ",".join(["1"] * 60_000), "--realisations", "17"], (2,), timeout=120)
    )
    cases += [
        Case(f"sweep --set {v!r}", [*base, "--vary", "rig.duration=1", "--set", v], (2,), timeout=120)
        for v in ["x", "rig.duration", "rig.duration=abc", "nope=1", "rig.duration=1,2", "rig.duration=lin:1:2:3"]
    ]
    cases.append(Case("sweep with no axis", base, (0, 2), timeout=300))
    cases.append(Case("sweep --experiment 4", [*base, "--vary", "rig.duration=1", "--experiment", "4"], (2,)))
    cases.append(Case("sweep --samples 5 without a draw axis", [*base, "--vary", "rig.duration=1", "--samples", "5"], (0, 2), timeout=300))
    tune = ["tune", str(PAPER), "-o", "out"]
    bad_sensor = [
        "encoder:0",
        "encoder:65",
        "encoder:-3",
        "encoder:x",
        "encoder:",
        "noise:-1",
        "noise:nan",
        "noise:inf",
        "noise:0",
        "ideal:3",
        "",
        "laser:3",
        "encoder:14+",
        "encoder:14+noise:",
        "encoder:14+encoder:12",
        "noise:1e400",
        "encoder:1" + "0" * 5000,
    ]
    cases += [Case(f"tune --sensor {v[:40]!r}", [*tune, "--sensor", v], (2,), timeout=120) for v in bad_sensor]
    for option, value in [
        ("--budget", "0"),
        ("--budget", "-1"),
        ("--budget", "1e9"),
        ("--budget", "100000000"),
        ("--max-roughness", "nan"),
        ("--max-roughness", "-1"),
        ("--max-roughness", "inf"),
        ("--realisations", "0"),
        ("--fresh-realisations", "-1"),
        ("--gain-interval", "2:1"),
        ("--gain-interval", "nan:1"),
        ("--gain-interval", "0:1"),
        ("--gain-interval", "1"),
        ("--inertia-ratio", "0:1"),
        ("--inertia-ratio", "-1:2"),
        ("--inertia-ratio", "2:1"),
        ("--friction", "-1:1"),
        ("--friction", "a:b"),
        ("--seed", "-1"),
        ("--seed", "x"),
        ("--workers", "0"),
    ]:
        cases.append(Case(f"tune {option} {value}", [*tune, "--sensor", "ideal", option, value], (2,), timeout=120))
    for option, value in [
        ("--time-limit", "0"),
        ("--time-limit", "inf"),
        ("--time-limit", "1e300"),
        ("--experiment", "3"),
        ("--set", "observer.bandwidth=200"),
        ("--set", "x"),
        ("--target", "cortex-m0"),
    ]:
        cases.append(Case(f"verify {option} {value}", ["verify", str(PAPER), option, value], (2,), timeout=120))
    for option, value in [
        ("--sensor-realisations", "-1"),
        ("--sensor-realisations", "x"),
        ("--sensor-realisations", "1e9"),
        ("--sensor-realisations", "10000000"),
        ("--target", "x"),
    ]:
        cases.append(Case(f"build {option} {value}", ["build", str(PAPER), "-o", "out", option, value], (2,), timeout=120))
    return cases


def c_dir_cases() -> list[Case]:
    """``verify --c-dir`` with C that is broken in a way a user could hand in: exit 1 (it
    fails a check) or 2 (it is not the design's C), never 3 or a hang."""

    def c_with(edit: Callable[[str], str], header: Callable[[str], str] = lambda t: t) -> Callable[[Path], None]:
        def setup(f: Path) -> None:
            subprocess.run([*RFTC, "generate", str(PAPER), "-o", str(f / "c")], check=True, capture_output=True)
            src, hdr = f / "c" / "paper.c", f / "c" / "paper.h"
            src.write_text(edit(src.read_text()))
            hdr.write_text(header(hdr.read_text()))

        return setup

    edits: list[tuple[str, Callable[[Path], None]]] = [
        ("empty paper.c", c_with(lambda t: "")),
        ("empty paper.h", c_with(lambda t: t, lambda h: "")),
        ("syntax error", c_with(lambda t: t + "\n}}}\n")),
        ("no paper_step", c_with(lambda t: t.replace("paper_real paper_step(", "paper_real paper_stepx("))),
        ("step returns NaN", c_with(lambda t: t.replace("    s->u = u;\n", "    s->u = u = (paper_real)NAN;\n"))),
        ("step exits", c_with(lambda t: "#include <stdlib.h>\n" + t.replace("    paper_real u;\n", "    paper_real u;\n    exit(0);\n", 1))),
        ("step aborts", c_with(lambda t: "#include <stdlib.h>\n" + t.replace("    paper_real u;\n", "    paper_real u;\n    abort();\n", 1))),
        ("endless loop in init", c_with(lambda t: t.replace("    int j;\n", "    int j;\n    for (;;) {}\n", 1))),
        ("NX changed in header", c_with(lambda t: t, lambda h: h.replace("#define PAPER_NX 5", "#define PAPER_NX 4"))),
        ("state without rejects", c_with(lambda t: t.replace("s->rejects", "s->faults"), lambda h: h.replace("    int rejects;", ""))),
        ("binary paper.c", lambda f: (c_with(lambda t: t)(f), (f / "c" / "paper.c").write_bytes(os.urandom(4000)))),
        ("#include </dev/zero>", c_with(lambda t: "#include </dev/zero>\n" + t)),
    ]
    return [Case(f"verify --c-dir: {label}", ["verify", str(PAPER), "--c-dir", "c"], (1, 2), setup=setup, timeout=400) for label, setup in edits]


def api_cases() -> list[Case]:
    paper = str(PAPER)
    calls = {
        "certified_design(None)": (2,),
        "certified_design(5)": (2,),
        "certified_design(b'x')": (2,),
        "certified_design({})": (2,),
        "certified_design({'name': 'x'})": (2,),
        "certified_design('no such file')": (2,),
        "certified_design('name = 1')": (2,),
        "certified_design('[[[')": (2,),
        f"certified_design({paper!r}, scalar='half')": (2,),
        f"certified_design({paper!r}, scheme=5)": (2,),
        f"certified_design({paper!r}, linear='yes')": (0, 2),
        f"certified_design({paper!r})": (0,),
        f"certified_design(open({paper!r}).read())": (0,),
        f"import tomllib; certified_design(tomllib.load(open({paper!r}, 'rb')))": (0,),
        f"certified_design({{**__import__('tomllib').load(open({paper!r}, 'rb')), 'x': object()}})": (2,),
        f"certified_design({str(ARM)!r})": (0, 2),
        "derive(None)": (2,),
        "parse_spec(None)": (2,),
        "parse_spec([])": (2,),
        "load_spec('/dev/zero')": (2,),
        "load_spec('/')": (2,),
        f"simulate({paper!r}, experiment=0)": (2,),
        f"simulate({paper!r}, experiment='1')": (2,),
        f"simulate({paper!r}, gain_factor=float('nan'))": (2,),
        f"simulate({paper!r}, gain_factor=-1)": (2,),
        f"simulate({paper!r}, encoder_bits=0)": (2,),
        f"simulate({paper!r}, encoder_bits=-5)": (2,),
        f"simulate({paper!r}, encoder_bits=10**6)": (2,),
        f"simulate({paper!r}, as_xarray=5)": (0, 2),
        f"linear_baseline({paper!r}, gain_factor=float('nan'))": (2,),
        f"linear_baseline({paper!r}, gain_factor=0)": (0, 2),
        f"linear_plant({paper!r}, sampled='x')": (0, 2),
        f"linearised_loop({paper!r}, gain_factor=-1)": (0, 2),
        f"linearised_loop({str(ARM)!r})": (2,),
        "read_traces('no such folder')": (2,),
        "read_traces(5)": (2,),
        f"build({paper!r}, output=None)": (2,),
        f"build({paper!r}, output='/dev/null')": (2,),
        f"report({paper!r}, output='/proc/x')": (2,),
        f"sweep({paper!r}, output='out', vary=5)": (2,),
        f"sweep({paper!r}, output='out', vary=['x'])": (2,),
        f"tune({paper!r}, output='out', sensor='laser:1')": (2,),
        f"tune({paper!r}, output='out', sensor=None)": (2,),
        "generate(None, 'out')": (2,),
        "verify(None)": (2,),
        "write_files(None, None)": (2,),
    }
    code = "from rftc import *\n"
    return [Case(f"api: {call[:70]}", [PYTHON, code + call], expect, timeout=300) for call, expect in calls.items()]


def python_target_cases() -> list[Case]:
    """The Python target's module called with bad arguments: an exception with a message
    (exit 2 from the driver), never a crash of the interpreter."""

    def setup(f: Path) -> None:
        subprocess.run([*RFTC, "generate", str(PAPER), "-o", str(f / "py"), "--target", "python"], check=True, capture_output=True)

    calls = [
        "c.step(float('nan'), [0, 0, 0])",
        "c.step(0.0, [0, 0])",
        "c.step(0.0, [0, 0, 0, 0])",
        "c.step('x', [0, 0, 0])",
        "c.step(0.0, None)",
        "c.step(1e308, [1e308, -1e308, 1e308])",
        "c.run([0.0] * 3, [[0, 0, 0]] * 2)",
        "c.run([], [])",
        "c.run([0.0] * 10, [[0, 0]] * 10)",
        "[c.step(10.0 ** k, [0, 0, 0]) for k in range(-300, 300, 7)]",
    ]
    prelude = "import sys, glob, importlib\nsys.path.insert(0, 'py')\nmod = importlib.import_module('paper')\nc = getattr(mod, 'Controller', None)\nc = c() if c else mod\n"
    return [Case(f"python target: {call[:60]}", [PYTHON, prelude + call], (0, 2), setup=setup, timeout=120) for call in calls]


def short_build_cases() -> list[Case]:
    def results_ok(f: Path, done: subprocess.CompletedProcess[str]) -> str | None:
        if done.returncode not in (0, 1):
            return None
        if not (f / "out" / "report.html").is_file() or not (f / "out" / "results.json").is_file():
            return "no report written"
        return None

    out = []
    for source, extra in [
        (PAPER, {"rig.duration": "2"}),
        (CHAIN, {"rig.duration": "2"}),
        (PAPER, {"rig.duration": "2", "observer.innovation_limit": False}),
        (ARM, {"rig.duration": "1"}),
    ]:
        for command in ("build", "report"):
            out.append(
                Case(
                    f"{command} {source.stem} {extra}",
                    [command, "s.toml", "-o", "out", "--sensor-realisations", "1"],
                    (0,),
                    setup=lambda f, s=source, e=extra: spec_set(f, s, e),
                    timeout=900,
                    check=results_ok,
                )
            )
    return out


ROUND_TWO = ("spec_key", "option_grammar", "output", "api", "python_target", "generate", "new", "c_dir", "verify_edge")


def round_two(families: tuple[str, ...] = ROUND_TWO) -> list[Case]:
    """The cases of ``families`` (each ``<family>_cases``), cheap first, so that a long round
    shows its findings early."""
    return [case for family in families for case in globals()[f"{family}_cases"]()]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--round", choices=("1", "2", "all"), default="all")
    parser.add_argument("--only", default="", help="run only the cases whose label holds this text")
    parser.add_argument("--families", default=",".join(ROUND_TWO), help="round 2's families to run (default all): " + ", ".join(ROUND_TWO))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rftc-attack-") as tmp:
        base = Path(tmp)
        cases: list[Case] = []
        if args.round in ("1", "all"):
            cases += name_cases() + number_cases() + fifo_cases() + misc_cases() + sweep_option_cases()
            cases += resume_cases(make_finished_sweep(base))
            if not args.quick:
                cases += build_cases() + [compile_limit_case()]
        if args.round in ("2", "all"):
            families = tuple(f for f in args.families.split(",") if f)
            cases += round_two(families)
            if not args.quick:
                cases += short_build_cases()
        cases = [c for c in cases if args.only in c.label]
        lock = threading.Lock()

        def one(case: Case) -> tuple[str, str]:
            outcome = run_case(case, base)
            if outcome[0] != "ok":  # as it happens: a long round shows its findings early
                with lock:
                    print(f"{outcome[0]:8} {case.label}: {outcome[1]}", flush=True)
            return outcome

        with ThreadPoolExecutor(args.jobs) as pool:
            outcomes = list(pool.map(one, cases))
    counts = Counter(kind for kind, _ in outcomes)
    print("\n| cases | ok | exit 3 | hang | crash | wrong 0 | other |\n|---|---|---|---|---|---|---|")
    print(f"| {len(cases)} | {counts['ok']} | {counts['exit 3']} | {counts['hang']} | {counts['crash']} | {counts['wrong 0']} | {counts['other']} |")
    return 0 if counts["ok"] == len(cases) else 1


if __name__ == "__main__":
    sys.exit(main())
