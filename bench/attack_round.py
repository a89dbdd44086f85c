"""Second attack round on issue 27's fixes: process-level cases against the rftc CLI.

Run: python bench/attack_round.py [--jobs J] [--quick]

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
RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]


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
    try:
        done = subprocess.run(
            [*RFTC, *argv],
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
    seconds = time.monotonic() - start
    err = (done.stderr or "").strip()
    if done.returncode < 0:
        return "crash", f"signal {-done.returncode}"
    if "Traceback" in err:
        return "crash", err.splitlines()[-1]
    if done.returncode == 3:
        return "exit 3", err.splitlines()[-1] if err else ""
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rftc-attack-") as tmp:
        base = Path(tmp)
        cases = name_cases() + number_cases() + fifo_cases() + misc_cases() + sweep_option_cases()
        cases += resume_cases(make_finished_sweep(base))
        if not args.quick:
            cases += build_cases() + [compile_limit_case()]
        with ThreadPoolExecutor(args.jobs) as pool:
            outcomes = list(pool.map(lambda c: run_case(c, base), cases))
    counts = Counter(kind for kind, _ in outcomes)
    for case, (kind, detail) in zip(cases, outcomes):
        if kind != "ok":
            print(f"{kind:8} {case.label}: {detail}")
    print("\n| cases | ok | exit 3 | hang | crash | wrong 0 | other |\n|---|---|---|---|---|---|---|")
    print(f"| {len(cases)} | {counts['ok']} | {counts['exit 3']} | {counts['hang']} | {counts['crash']} | {counts['wrong 0']} | {counts['other']} |")
    return 0 if counts["ok"] == len(cases) else 1


if __name__ == "__main__":
    sys.exit(main())
