"""The ``rftc`` command line: parse arguments, run a command, map errors to exit codes.

Exit codes: 0 ok, 1 a check failed, 2 bad input (spec or arguments), 3 internal error, 130 interrupted (Ctrl-C).
Errors are one line on stderr; set RFTC_DEBUG=1 to see the traceback of an internal one.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

from rftc.commands.build import add_parsers as add_report_parsers
from rftc.commands.joints_design import joints_design_command
from rftc.commands.sweep import add_parser as add_sweep_parser
from rftc.commands.tune import add_parser as add_tune_parser
from rftc.commands.verify import add_parser as add_verify_parser
from rftc.designer.design import derive
from rftc.designer.errors import EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_INTERNAL, EXIT_OK, RftcError
from rftc.designer.joints import JointsSpec, derive_joints, load_any_spec
from rftc.designer.sensor_check import sensor_warning
from rftc.designer.serialize import design_to_dict
from rftc.designer.spec.model import SCALARS, SCHEMES, parse_spec_text
from rftc.designer.spec.names import check_name, name_from
from rftc.designer.summary import format_summary
from rftc.designer.targets import target_names
from rftc.designer.templating import render
from rftc.output.streams import GuardedStdout, reserve_standard_descriptors
from rftc.output.writer import count_files, write_files, write_new
from rftc.pipeline import certified_any, generate

Command = Callable[[argparse.Namespace], int]
#: the shell's code for a run ended by SIGINT (128 + 2): Ctrl-C is the user's choice, not an internal error
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def cmd_design(args: argparse.Namespace) -> int:
    parsed = load_any_spec(args.spec)
    if isinstance(parsed, JointsSpec):
        return joints_design_command(derive_joints(parsed), args.json)
    design = derive(parsed)
    warning = sensor_warning(design) if design.certified else None
    if args.json:
        print(json.dumps({**design_to_dict(design), "sensor_warning": warning}, indent=2, ensure_ascii=False))
    else:
        print(format_summary(design))
        if warning:
            print(f"warning: {warning}")
    return EXIT_OK if design.certified else EXIT_CHECK_FAILED


def cmd_new(args: argparse.Namespace) -> int:
    path = Path(args.path)
    name = check_name(args.name, "--name") if args.name is not None else name_from(path.stem)
    text = starter_text(name, str(path), args.order, args.disturbance_order)
    parse_spec_text(text, "starter")  # the starter must always be a valid spec
    write_new(path, text, args.force)
    print(f"wrote {path}; check it with: rftc design {path}")
    return EXIT_OK


#: the orders ``rftc new`` writes a spec for: up to the fourth, each checked to build (tests/test_starter_orders.py)
STARTER_MAX_ORDER = 4


def starter_text(name: str, path: str, n: int = 2, m: int = 2) -> str:
    """The commented starter spec for plant order ``n`` and disturbance order ``m``: poles at
    -10 (controller) and a bandwidth of 40 (observer), and the ι every rule admits for N = n + m."""
    from fractions import Fraction
    from math import comb

    from rftc.designer.errors import SpecError
    from rftc.designer.numbers import format_fraction
    from rftc.designer.powers import valid_iota

    for flag, value in (("--order", n), ("--disturbance-order", m)):
        if not 1 <= value <= STARTER_MAX_ORDER:
            raise SpecError(flag, f"must be an integer from 1 to {STARTER_MAX_ORDER} (e.g. 2)", value)
    gains = [comb(n, k) * 10 ** (n - k) for k in range(n)]  # (s + 10)^n: c_1 = 10^n ... c_n = 10 n
    return render(
        "spec/starter.toml.jinja",
        name=name,
        path=path,
        n=n,
        m=m,
        iota=format_fraction(valid_iota(n + m)),
        iota_bound=format_fraction(Fraction(-1, n + m)),
        example_poles=", ".join(["-10"] * n),
        example_gains=", ".join(str(g) for g in gains),
    )


def cmd_generate(args: argparse.Namespace) -> int:
    design = certified_any(args.spec, linear=args.linear, scalar=args.scalar, scheme=args.scheme)
    files = generate(design, args.target)
    written = write_files(args.output, files, force=args.force)
    print(f"wrote {count_files(len(written))} for {design.name} to {args.output}: {', '.join(p.name for p in written)}")
    return EXIT_OK


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rftc")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rftc",
        description=(
            "Exact design, C code generation and verification of robust finite-time output "
            "feedback (FTSO observer eq. 11, finite-time law eq. 12) and its linear GPIO/GPI "
            "baseline (eq. 21)."
        ),
        epilog="Exit codes: 0 ok, 1 a check failed, 2 bad input, 3 internal error, 130 interrupted (Ctrl-C).",
    )
    parser.add_argument("--version", action="version", version=f"rftc {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    design = sub.add_parser(
        "design",
        help="derive gains, powers and Hurwitz certificates from a spec and print them",
        description="Derive the design exactly and print gains, powers, Routh certificates and warnings. "
        "Exit 1 when a characteristic polynomial is not Hurwitz.",
    )
    design.add_argument("spec", metavar="SPEC", help="path of the TOML design spec")
    design.add_argument("--json", action="store_true", help="print the design as one JSON object")
    design.set_defaults(func=cmd_design)
    new = sub.add_parser(
        "new",
        help="write a commented starter spec",
        description="Write a commented starter spec to PATH (never overwrites without --force).",
    )
    new.add_argument("path", metavar="PATH", help="where to write the spec (e.g. my-design.toml)")
    new.add_argument("--name", help="design name, a lower-case C identifier (default: made from the file name)")
    new.add_argument("--force", action="store_true", help="overwrite PATH if it exists")
    new.add_argument("--order", type=int, default=2, metavar="N", help=f"plant order n, 1..{STARTER_MAX_ORDER} (default 2)")
    new.add_argument("--disturbance-order", type=int, default=2, metavar="M", help=f"disturbance order m, 1..{STARTER_MAX_ORDER} (default 2)")
    new.set_defaults(func=cmd_new)
    gen = sub.add_parser(
        "generate",
        help="write the controller for a target: standalone C99 (default), a Python module, an FMI 2.0 FMU or a Cortex-M4F build",
        description="Generate the code of the design (or of its linear baseline with --linear) into DIR. "
        "Everything is rendered first, then moved into place; files rftc did not generate are never "
        "overwritten without --force.",
    )
    gen.add_argument("spec", metavar="SPEC", help="path of the TOML design spec")
    gen.add_argument("-o", "--output", metavar="DIR", required=True, help="folder to write (created if missing)")
    gen.add_argument("--linear", action="store_true", help="generate the linear GPIO/GPI baseline (iota = 0, rho = 1)")
    gen.add_argument("--scalar", choices=SCALARS, help="override codegen.scalar of the spec")
    gen.add_argument("--scheme", choices=SCHEMES, help="override codegen.scheme of the spec")
    gen.add_argument(
        "--target",
        default="c99",
        metavar="TARGET",
        help=f"what to write: {', '.join(target_names())} (default c99: NAME.h, NAME.c, an example, a Makefile, a CMakeLists.txt)",
    )
    gen.add_argument("--force", action="store_true", help="overwrite files in DIR that rftc did not generate")
    gen.set_defaults(func=cmd_generate)
    add_verify_parser(sub)
    add_report_parsers(sub)
    add_sweep_parser(sub)
    add_tune_parser(sub)
    return parser


#: rftc's matrices are tiny (7 × 7 for the paper's loop): BLAS threads would only spin, on
#: the cores the pool's workers need. Set before numpy loads (the commands import it lazily).
SINGLE_THREADED_BLAS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def main(argv: Sequence[str] | None = None) -> int:
    for name in SINGLE_THREADED_BLAS:
        os.environ.setdefault(name, "1")
    closed_stdout = sys.stdout is None
    reserve_standard_descriptors()
    out = GuardedStdout(None if closed_stdout else sys.stdout)
    command = "rftc"
    try:
        with contextlib.redirect_stdout(out):
            args = build_parser().parse_args(argv)
            command = f"rftc {args.command}"
            code = _dispatch(args, command)
    finally:
        out.flush()
    if out.error is not None:
        print(f"{command}: stdout: cannot be written ({out.error.strerror or out.error})", file=sys.stderr)
        return EXIT_BAD_INPUT
    return code


def _dispatch(args: argparse.Namespace, command: str) -> int:
    func: Command = args.func
    try:
        return func(args)
    except RftcError as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        again = f"; {command} {args.spec} ... --resume continues where it stopped" if hasattr(args, "resume") else ""
        print(f"{command}: interrupted (Ctrl-C){again}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, exit 3
        if os.environ.get("RFTC_DEBUG"):
            traceback.print_exc()
        print(f"{command}: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_INTERNAL


def run() -> None:
    sys.exit(main())
