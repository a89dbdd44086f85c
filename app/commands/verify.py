"""``rftc verify SPEC [--c-dir DIR]``: the generated C against the CasADi reference.

Runs the checks of ``verification/checks/verify.py`` for the design and its linear baseline
on a paper experiment of the rig (default 1), prints one table, and exits 0 when every
check passes, 1 when any fails, 2 on bad input (via SpecError, one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

from rftc.designer.errors import EXIT_CHECK_FAILED, EXIT_OK, SpecError
from rftc.designer.joints import JointsDesign
from rftc.designer.joints_at import joints_at_values
from rftc.designer.numbers import parse_number
from rftc.designer.spec.at import at_values
from rftc.designer.targets.cortex_m4f.target import BOARDS, Board
from rftc.pipeline import certified_any, verify
from rftc.verification.paper_facts import PAPER_EXP1_BANDS, PAPER_KIND

if TYPE_CHECKING:  # the CasADi-based modules load only when verify runs, not for every rftc command
    from rftc.verification.checks.verify import VerificationReport
    from rftc.verification.experiments import Experiment


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``verify`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "verify",
        help="compile the generated C and check it against the independent CasADi reference",
        description="Check the C of the design and of its linear baseline against the CasADi reference on "
        "a paper experiment of the spec's [rig]: one-sample and free-running replay, C in the closed loop, "
        "the C API. Exit 0 when every check passes, 1 when any fails, 2 on bad input.",
    )
    p.add_argument("spec", metavar="SPEC", help="path of the TOML design spec (its [rig], or the chain with its defaults)")
    p.add_argument(
        "--c-dir",
        metavar="DIR",
        help="take the design's C (NAME.h, NAME.c) from DIR instead of generating it; "
        "the baseline's C is taken from DIR too when NAME_gpic.h is there, else generated",
    )
    p.add_argument("--experiment", type=int, choices=(1, 2), default=1, help="paper experiment: 1 offload (default), 2 onload")
    p.add_argument(
        "--set",
        metavar="PARAMETER=VALUE",
        action="append",
        default=[],
        help="a codegen.tunable build: set PARAMETER (e.g. observer.bandwidth) to VALUE in the C after every init, "
        "and check it against the reference of the spec regenerated at VALUE (repeatable); for a multi-joint design "
        "joint.J.PARAMETER sets joint J's (e.g. joint.1.observer.bandwidth), PARAMETER alone every joint's",
    )
    p.add_argument(
        "--target",
        choices=tuple(BOARDS),
        help="also run the C on this Cortex-M target's board, emulated by QEMU (processor-in-the-loop): the replays and "
        "the closed loop with the plant on the host, the closed loop against the host C's, instructions per step "
        "(needs arm-none-eabi-gcc, newlib and qemu-system-arm; docs/targets-cortex-m.md)",
    )
    p.add_argument(
        "--time-limit",
        metavar="SECONDS",
        help="the CPU time one check's run of the C may use before it is stopped and the check fails (default: 10 s + 0.1 ms "
        "per sample of the experiment); CPU time, so a busy machine does not run it out. A run that uses no CPU (it sleeps "
        "or blocks) is stopped after 20 times this in wall-clock time, never less than 5 minutes",
    )
    p.set_defaults(func=cmd_verify)


def parse_settings(pairs: list[str]) -> dict[str, Fraction]:
    """``--set PARAMETER=VALUE`` pairs: exact values, no repeats (the names are checked against the spec later)."""
    out: dict[str, Fraction] = {}
    for pair in pairs:
        key, eq, value = pair.partition("=")
        if not eq or not key:
            raise SpecError("--set", "must be PARAMETER=VALUE", pair)
        if key in out:
            raise SpecError("--set", "must not set a parameter twice", key)
        out[key] = parse_number(value, f"--set {key}")
    return out


def _fmt(value: float | None) -> str:
    if value is None:
        return "-"
    return "inf" if math.isinf(value) else f"{value:.2e}"


def format_reports(reports: list[VerificationReport], exp: Experiment, samples: int) -> str:
    """The verify table, the timings and the error bands, as text."""
    channel = exp.channel
    unit = f" {channel.unit}" if channel.unit else ""
    lines = [
        f"rftc verify: experiment {exp.number} (A = {float(exp.amplitude):g}{unit}, {float(exp.frequency):g} Hz, "
        f"{float(exp.duration):g} s = {samples} samples{', load on' if exp.load else ''})",
        "",
        *_check_lines(reports),
    ]
    for rep in reports:
        t = rep.timings
        parts = [f"C {rep.source}"]
        for key in ("reference", "C build", "C replay", "C closed loop", *(k for k in t if k.startswith("cortex"))):
            if key in t:
                rate = f", {samples / t[key]:.3g} samples/s" if (key == "reference" or key.endswith("closed loop")) and t[key] > 0 else ""
                parts.append(f"{key} {t[key]:.3f} s{rate}")
        lines.append(f"{rep.name}: " + "; ".join(parts))
    sym = channel.symbol
    lines.append(f"\nerror band {sym} - {sym}_r over t in [{exp.band_window[0]:g}, {exp.band_window[1]:g}] s{',' + unit if unit else ''}:")
    for rep in reports:
        for label, (lo, hi) in rep.bands.items():
            lines.append(f"  {rep.name:<14}{label:<20}[{lo:+.5g}, {hi:+.5g}]")
    if exp.number == 1 and exp.kind == PAPER_KIND:
        lines.append("  paper (hardware, Fig. 3-4): " + ", ".join(f"{k} [{lo:+.4f}, {hi:+.4f}]" for k, (lo, hi) in PAPER_EXP1_BANDS.items()))
    lines.append("\n" + _summary(reports))
    return "\n".join(lines)


def _check_lines(reports: list[VerificationReport]) -> list[str]:
    """The table of checks, every J: one row per check, then a blank line."""
    lines = [f"{'design':<14}{'check':<42}{'deviation':>10}{'tolerance':>11}  result  note"]
    for rep in reports:
        for c in rep.checks:
            mark = "info" if c.info else "pass" if c.passed else "FAIL"
            lines.append(f"{c.design:<14}{c.name:<42}{_fmt(c.value):>10}{_fmt(c.tolerance):>11}  {mark:<6}  {c.note}")
    return [*lines, ""]


def _summary(reports: list[VerificationReport]) -> str:
    checks = [c for rep in reports for c in rep.checks if not c.info]
    failed = [c for c in checks if not c.passed]
    return f"verify: {len(checks) - len(failed)} of {len(checks)} checks passed" + (
        f"; FAILED: {', '.join(f'{c.design}: {c.name}' for c in failed)}" if failed else ""
    )


#: the largest --time-limit: a week of CPU, far beyond any check (docs/limits.md)
MAX_TIME_LIMIT = 604800.0


def _seconds(text: str | None) -> float | None:
    """``--time-limit``: a positive, finite number of seconds (None: the default)."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise SpecError("--time-limit", "must be a positive number of seconds", text)
    if value > MAX_TIME_LIMIT:
        # the child's CPU limit (setrlimit) takes whole seconds in a C long: 1e300 overflowed
        # it and the check failed as 'results could not be sent back' (attack round 2)
        raise SpecError("--time-limit", f"must be at most {MAX_TIME_LIMIT:g} seconds (e.g. 600)", text)
    return value


def target_board(target: str | None, settings: dict[str, Fraction]) -> Board | None:
    """``--target``: its board, once its toolchain is found (exit 2 naming what is missing)."""
    if target is None:
        return None
    from rftc.verification.pil.board import missing_tools

    board = BOARDS[target]
    if settings:
        raise SpecError("--target", "runs the C as generated: it cannot be combined with --set", target)
    missing = missing_tools(board)
    if missing:
        raise SpecError("--target", f"needs {', '.join(missing)} (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)", target)
    return board


def readable_c_dir(folder: Path, name: str) -> Path:
    """``folder`` when it is a folder this process may list and holds readable regular files
    NAME.h and NAME.c; SpecError naming the rule otherwise (a folder the user may not read
    raised PermissionError from the checks themselves)."""
    try:
        if not folder.is_dir():
            raise SpecError("--c-dir", "must be an existing folder", str(folder))
        if not os.access(folder, os.R_OK | os.X_OK):
            raise SpecError("--c-dir", "cannot be read (permission denied)", str(folder))
        for file in (folder / f"{name}.h", folder / f"{name}.c"):
            if not file.is_file():
                raise SpecError("--c-dir", f"must contain {name}.h and {name}.c (regular files)", str(folder))
            if not os.access(file, os.R_OK):
                raise SpecError("--c-dir", f"cannot read {file.name} (permission denied)", str(folder))
            try:
                # C source is text: random bytes were exit 3 (UnicodeDecodeError) where the
                # checks read it (attack round 2)
                file.read_bytes().decode("utf-8")
            except UnicodeDecodeError:
                raise SpecError("--c-dir", f"{file.name} is not UTF-8 text", str(folder)) from None
    except OSError as exc:
        raise SpecError("--c-dir", f"cannot be read ({exc.strerror or exc})", str(folder)) from None
    return folder


def cmd_verify(args: argparse.Namespace) -> int:
    """Handler of ``rftc verify``; returns the exit code."""
    from rftc.verification.experiments import paper_experiment, sample_count

    time_limit = _seconds(args.time_limit)
    chosen = certified_any(args.spec)
    if isinstance(chosen, JointsDesign):
        return _verify_joints(args, chosen, time_limit)
    design = chosen
    settings = parse_settings(args.set)
    at_values(design.spec, settings)  # bad names or values: exit 2 before anything runs
    given = None
    if args.c_dir is not None:
        given = readable_c_dir(Path(args.c_dir), design.name)
    board = target_board(args.target, settings)
    exp = paper_experiment(design.spec, args.experiment)
    reports = verify(design, c_dir=given, experiment=args.experiment, settings=settings, time_limit=time_limit, board=board)
    print(format_reports(reports, exp, sample_count(exp.duration, design.spec.ts)))
    failed = [c for r in reports for c in r.checks if not c.passed]
    if failed:
        names = ", ".join(f"{c.design}: {c.name}" for c in failed)
        print(f"rftc verify: {len(failed)} check{'s' if len(failed) > 1 else ''} failed ({names})", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def _verify_joints(args: argparse.Namespace, design: JointsDesign, time_limit: float | None) -> int:
    """A multi-joint design: :func:`rftc.pipeline.verify` (the single joint's checks that
    have a meaning for J joints, each call of the C in a forked child with a time limit:
    a crash, abort or hang of the C is one line and exit 1), as one table."""
    from rftc.verification.experiments import CLOSED_LOOP_S

    settings = parse_settings(args.set)
    joints_at_values(design.spec, settings)  # bad keys or values: exit 2 before anything runs
    board = target_board(args.target, settings)
    c_dir = None
    if args.c_dir is not None:
        c_dir = readable_c_dir(Path(args.c_dir), design.name)
    reports = verify(design, c_dir=c_dir, experiment=args.experiment, time_limit=time_limit, settings=settings, board=board)
    ts = float(design.spec.ts)
    samples = 2 * int(round(CLOSED_LOOP_S / ts))
    loads = ", loads on" if args.experiment == 2 else ""
    print(f"rftc verify: {design.J} joints on the arm, experiment {args.experiment} ({samples * ts:g} s = {samples} samples{loads})\n")
    print("\n".join(_check_lines(reports)))
    for rep in reports:
        print(f"{rep.name}: C {rep.source}; " + "; ".join(f"{k} {v:.3f} s" for k, v in rep.timings.items()))
    print("\nerror band q_j - q_j,r over the second half, rad:")
    for rep in reports:
        for label, (lo, hi) in rep.bands.items():
            print(f"  {rep.name:<14}{label:<20}[{lo:+.5g}, {hi:+.5g}]")
    print("\n" + _summary(reports))
    failed = [c for rep in reports for c in rep.checks if not c.passed]
    if failed:
        names = ", ".join(f"{c.design}: {c.name}" for c in failed)
        print(f"rftc verify: {len(failed)} check{'s' if len(failed) > 1 else ''} failed ({names})", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK
