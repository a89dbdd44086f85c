"""What ``rftc build`` and ``rftc report`` do with DIR for designs of any J: refuse foreign
files before the long steps run (:func:`precheck`), then write everything in one move and
return the exit code (:func:`finish`). Apart from ``build_command`` so that the multi-joint
build (``joints_build``) and it need not import each other."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rftc.designer.errors import EXIT_CHECK_FAILED, EXIT_OK
from rftc.output.writer import check_target, count_files, write_files
from rftc.pipeline import CFiles


def precheck(out: str, figures: list[str], c_files: CFiles | None, force: bool) -> None:
    """Refuse a DIR holding foreign files where rftc will write, before the long steps run:
    the report's files, ``figures`` and, unless None, the C under ``c/NAME/``."""
    names = ["report.html", "report.md", "results.json", *figures]
    names += [f"c/{name}/{fname}" for name, generated in (c_files or {}).items() for fname in generated]
    check_target(out, names, force)


def finish(command: str, args: argparse.Namespace, files: dict[str, str | bytes], c_files: CFiles | None, passed: bool, start: float) -> int:
    """Write ``files`` (and, unless None, ``c_files`` under ``c/NAME/``) into DIR in one move,
    say so, and return the exit code: 1 when a verification check failed."""
    for name, generated in (c_files or {}).items():
        files.update({f"c/{name}/{fname}": text for fname, text in generated.items()})
    out = Path(args.output)
    write_files(args.output, files, force=args.force)
    total = time.perf_counter() - start
    print(
        f"rftc {command}: wrote {count_files(len(files))} to {out} in {total:.1f} s; open {out / 'report.html'} in a browser"
        + (f"; the C is in {out / 'c'}" if c_files else "")
    )
    if not passed:
        print(f"rftc {command}: verification failed; see the Verification section of the report", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return EXIT_OK
