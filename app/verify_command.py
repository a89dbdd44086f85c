"""``rftc verify SPEC [--c-dir DIR]``: the generated C against the CasADi reference.

Runs the checks of ``verification/checks.py`` for the design and its linear baseline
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
from rftc.designer.numbers import parse_number
from rftc.designer.tunable import at_values
from rftc.pipeline import certified_any, verify
from rftc.verification.paper_facts import PAPER_EXP1_BANDS, PAPER_KIND

if TYPE_CHECKING:  # the CasADi-based modules load only when verify runs, not for every rftc command
    from rftc.verification.checks import VerificationReport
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
        "and check it against the reference of the spec regenerated at VALUE (repeatable)",
    )
    p.add_argument(
        "--time-limit",
        metavar="SECONDS",
        help="the longest one check's run of the C may take before it is stopped and the check fails (default: 10 s + 0.1 ms per sample of the experiment)",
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
        f"{'design':<14}{'check':<40}{'deviation':>10}{'tolerance':>11}  result  note",
    ]
    for rep in reports:
        for c in rep.checks:
            mark = "info" if c.info else "pass" if c.passed else "FAIL"
            lines.append(f"{c.design:<14}{c.name:<40}{_fmt(c.value):>10}{_fmt(c.tolerance):>11}  {mark:<6}  {c.note}")
    lines.append("")
    for rep in reports:
        t = rep.timings
        parts = [f"C {rep.source}"]
        for key in ("reference", "C build", "C replay", "C closed loop"):
            if key in t:
                rate = f", {samples / t[key]:.3g} samples/s" if key in ("reference", "C closed loop") and t[key] > 0 else ""
                parts.append(f"{key} {t[key]:.3f} s{rate}")
        lines.append(f"{rep.name}: " + "; ".join(parts))
    sym = channel.symbol
    lines.append(f"\nerror band {sym} - {sym}_r over t in [{exp.band_window[0]:g}, {exp.band_window[1]:g}] s{',' + unit if unit else ''}:")
    for rep in reports:
        for label, (lo, hi) in rep.bands.items():
            lines.append(f"  {rep.name:<14}{label:<20}[{lo:+.5g}, {hi:+.5g}]")
    if exp.number == 1 and exp.kind == PAPER_KIND:
        lines.append("  paper (hardware, Fig. 3-4): " + ", ".join(f"{k} [{lo:+.4f}, {hi:+.4f}]" for k, (lo, hi) in PAPER_EXP1_BANDS.items()))
    checks = [c for rep in reports for c in rep.checks if not c.info]
    failed = [c for c in checks if not c.passed]
    lines.append(
        f"\nverify: {len(checks) - len(failed)} of {len(checks)} checks passed"
        + (f"; FAILED: {', '.join(f'{c.design}: {c.name}' for c in failed)}" if failed else "")
    )
    return "\n".join(lines)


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
    return value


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
    exp = paper_experiment(design.spec, args.experiment)
    reports = verify(design, c_dir=given, experiment=args.experiment, settings=settings, time_limit=time_limit)
    print(format_reports(reports, exp, sample_count(exp.duration, design.spec.ts)))
    failed = [c for r in reports for c in r.checks if not c.passed]
    if failed:
        names = ", ".join(f"{c.design}: {c.name}" for c in failed)
        print(f"rftc verify: {len(failed)} check{'s' if len(failed) > 1 else ''} failed ({names})", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK


def _verify_joints(args: argparse.Namespace, design: JointsDesign, time_limit: float | None) -> int:
    """A multi-joint design: replay and closed loop of the design's and the baseline's C
    against the independent reference of eq. 20 on the rig's arm (DESIGN.md §9). The
    verification runs in one forked child with a time limit, as a single joint's checks
    do one by one (``c_child``): a crash, abort or hang of the C is one line and exit 1."""
    from rftc.verification.c_child import default_time_limit, run_in_child
    from rftc.verification.joints_experiments import CLOSED_LOOP_S, REPLAY_TOL, check_run, prepare_verify_joints, verify_joints

    if args.set:
        # a malformed pair gets its own message first; a well-formed one has nothing to set
        key = next(iter(parse_settings(args.set)))
        raise SpecError("--set", "must name a parameter of codegen.tunable (none: a multi-joint design's gains are compiled in)", key)
    if getattr(design.spec.rig, "kind", None) != "arm":
        raise SpecError("rig.kind", 'a multi-joint verify runs on [rig] kind = "arm"', getattr(design.spec.rig, "kind", None))
    given: dict[str, dict[str, str]] = {}
    if args.c_dir is not None:
        folder = Path(args.c_dir)
        if not (folder / f"{design.name}.h").is_file() or not (folder / f"{design.name}.c").is_file():
            raise SpecError("--c-dir", f"must contain {design.name}.h and {design.name}.c", str(folder))
        for name in (design.name, f"{design.name}_gpic"):
            if (folder / f"{name}.h").is_file() and (folder / f"{name}.c").is_file():
                given[name] = {f"{name}.{ext}": (folder / f"{name}.{ext}").read_text() for ext in ("h", "c")}
    check_run(design)  # the run's lengths and rates: exit 2 before the child forks
    prepare_verify_joints(design)
    samples = 2 * int(round(CLOSED_LOOP_S / float(design.spec.ts)))
    limit = time_limit if time_limit is not None else default_time_limit(samples) + 60  # + the reference's Python loop
    results = run_in_child(f"{design.name}: check 'replay and closed loop'", limit, lambda: verify_joints(design, given, args.experiment))
    print(f"{'controller':<14}{'replay tau':>12}{'replay xhat':>13}{'loop |dq| rad':>15}{'bound rad':>11}  verdict")
    for v in results:
        print(f"{v.name:<14}{v.replay_tau:>12.2e}{v.replay_xhat:>13.2e}{v.closed_loop_dq:>15.2e}{v.bound_dq:>11.2e}  {'pass' if v.passed else 'FAIL'}")
    print(f"replay bound {REPLAY_TOL:.0e} of each signal's range; closed loop over {CLOSED_LOOP_S} s on the arm, experiment {args.experiment}")
    failed = [v.name for v in results if not v.passed]
    if failed:
        print(f"rftc verify: the C of {', '.join(failed)} disagrees with the reference", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK
