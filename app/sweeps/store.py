"""A sweep's files: ``sweep.json`` (the plan) and ``runs.csv`` (one row per run, as it goes).

Rows are appended in one ``write`` per finished task and flushed, so a killed sweep loses
at most the task in flight; a line cut short by the kill has no newline and is dropped on
``--resume``. A row is identified by (point, realisation): resuming skips every pair the
file holds, so no row is computed twice or lost. ``--resume`` refuses a folder whose
``sweep.json`` describes another plan (spec, axes, realisations, seed, experiment).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import stat
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rftc.designer.errors import SpecError
from rftc.designer.targets import BANNER_MARK
from rftc.output.writer import is_generated

PLAN_FILE, RUNS_FILE, SUMMARY_FILE = "sweep.json", "runs.csv", "summary.json"
BOOL_COLUMNS = frozenset({"stable", "diverged", "certified"})
INT_COLUMNS = frozenset({"point", "realisation", "seed", "samples", "noise_seed"})
_INTEGER = re.compile(r"-?[0-9]{1,20}")
_FLOAT = re.compile(r"-?(?:[0-9]+(?:\.[0-9]*)?(?:e[+-]?[0-9]+)?|inf)|nan")  # repr of a float
FLOAT_COLUMNS = frozenset({"peak_error", "band_min", "band_max", "band_width", "rms_error", "roughness", "max_abs_u", "seconds", "offset_counts"})


def format_value(value: object) -> str:
    """CSV text of one cell: floats by repr (they read back bit for bit), booleans as true/false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def parse_value(column: str, text: str) -> object:
    """The inverse of :func:`format_value` for the known columns; other columns stay text."""
    if column in BOOL_COLUMNS:
        return text == "true"
    if column in INT_COLUMNS:
        return int(text)
    if column in FLOAT_COLUMNS:
        return float(text)
    return text


def parse_cell(column: str, text: str) -> object:
    """:func:`parse_value`, strict: ValueError (its message the rule) for a cell rftc would
    not have written (an integer column holding "nan" or "1.5", a boolean "yes")."""
    if column in BOOL_COLUMNS:
        if text not in ("true", "false"):
            raise ValueError(f"must be true or false, got {text[:40]!r}")
        return text == "true"
    if column in INT_COLUMNS:
        if not _INTEGER.fullmatch(text):
            raise ValueError(f"must be an integer, got {text[:40]!r}")
        return int(text)
    if column in FLOAT_COLUMNS:
        if not _FLOAT.fullmatch(text):
            raise ValueError(f"must be a number, got {text[:40]!r}")
        return float(text)
    return text


def _line(columns: Sequence[str], row: dict[str, object]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([format_value(row[c]) for c in columns])
    return buf.getvalue()


#: Longest field ``--resume`` reads: the csv module's own limit (128 KiB), stated here so
#: that a longer one is a line naming the row rather than csv.Error.
MAX_FIELD = 128 * 1024

#: A row's check on ``--resume``: the reason it does not belong to this sweep, or None.
RowCheck = Callable[[dict[str, object]], "str | None"]


def regular_file_or_missing(path: Path, option: str) -> bool:
    """Whether ``path`` is a regular file (False when it does not exist); SpecError for a
    folder, a FIFO (whose reading or writing would block), a device or a socket."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise SpecError(option, f"cannot be read ({exc.strerror or exc})", str(path)) from None
    if not stat.S_ISREG(mode):
        what = "a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else "a device or a socket"
        raise SpecError(option, f"must be a regular file, not {what}", str(path))
    return True


class RunStore:
    """``runs.csv`` opened for appending; :meth:`done` says which runs it already holds.

    On ``--resume`` every row is checked before anything runs: its cells must parse (an
    integer column an integer, a float column a float, a boolean column true or false),
    the row must be as long as the header, and ``check`` (the plan's rules: the point and
    realisation in range, the swept values and the seed those of the plan, no pair twice)
    must accept it; the first row that fails is a SpecError naming its line.
    """

    def __init__(self, folder: Path, columns: Sequence[str], resume: bool, check: RowCheck | None = None) -> None:
        self.path = folder / RUNS_FILE
        self.columns = tuple(columns)
        self.rows: list[dict[str, object]] = []
        if resume and regular_file_or_missing(self.path, "--resume"):
            self.rows = self._read_and_repair(check)
        else:
            regular_file_or_missing(self.path, "--output")
            self.path.write_text(_line(self.columns, dict(zip(self.columns, self.columns))))
        self._handle = self.path.open("a", encoding="utf-8", newline="")

    def _read_and_repair(self, check: RowCheck | None) -> list[dict[str, object]]:
        raw = self.path.read_bytes()
        complete = raw[: raw.rfind(b"\n") + 1]  # a line cut by a kill has no newline yet
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = complete[: exc.start].count(b"\n") + 1
            raise SpecError("--resume", f"{self.path} line {line}: is not UTF-8 text (not a runs.csv rftc wrote)") from None
        if "\0" in text:
            line = text[: text.index("\0")].count("\n") + 1
            raise SpecError("--resume", f"{self.path} line {line}: holds a NUL byte (not a runs.csv rftc wrote)")
        rows = self._parse(text, check)
        if len(complete) != len(raw):
            with self.path.open("r+b") as handle:
                handle.truncate(len(complete))
        if rows is None:
            self.path.write_text(_line(self.columns, dict(zip(self.columns, self.columns))))
            return []
        return rows

    def _parse(self, text: str, check: RowCheck | None) -> list[dict[str, object]] | None:
        lines = [line for line in text.split("\n")[:-1]]  # rftc writes "\n" alone; the text ends with one
        if not lines:
            return None
        header = next(csv.reader(lines[:1]), [])
        if tuple(header) != self.columns:
            raise SpecError("--resume", f"{self.path} has other columns than this sweep writes", ",".join(header)[:200])
        rows = []
        for number, line in enumerate(lines[1:], start=2):
            where = f"{self.path} line {number}"
            if len(line) > MAX_FIELD:
                raise SpecError("--resume", f"{where}: is longer than {MAX_FIELD} characters (not a row rftc wrote)")
            cells = next(csv.reader([line]), [])
            if not cells:
                continue
            if len(cells) != len(header):
                raise SpecError("--resume", f"{where}: has {len(cells)} fields, the header {len(header)}")
            row = {}
            for column, cell in zip(header, cells):
                try:
                    row[column] = parse_cell(column, cell)
                except ValueError as exc:
                    raise SpecError("--resume", f"{where}: {column} {exc}") from None
            reason = check(row) if check is not None else None
            if reason is not None:
                raise SpecError("--resume", f"{where}: {reason}; use a new --output or --force")
            rows.append(row)
        return rows

    def done(self) -> set[tuple[int, int]]:
        return {(int(r["point"]), int(r["realisation"])) for r in self.rows}  # type: ignore[call-overload]

    def append(self, rows: Iterable[dict[str, object]]) -> None:
        rows = list(rows)
        self._handle.write("".join(_line(self.columns, r) for r in rows))
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self.rows += [{c: parse_value(c, format_value(r[c])) for c in self.columns} for r in rows]

    def close(self) -> None:
        self._handle.close()


def prepare_folder(folder: Path, plan: dict[str, Any], resume: bool, force: bool) -> None:
    """Create ``folder`` and write ``sweep.json``, or check that it holds this very plan.

    Raises SpecError (nothing written) when the folder holds another sweep or files rftc
    did not write.
    """
    try:
        if folder.exists() and not folder.is_dir():
            raise SpecError("--output", "must be a folder, not a file", str(folder))
    except OSError as exc:  # a name too long was exit 3 (attack round 2)
        raise SpecError("--output", f"cannot be written ({exc.strerror or exc})", str(folder)) from None
    plan_path, runs_path = folder / PLAN_FILE, folder / RUNS_FILE
    if resume:
        if not regular_file_or_missing(plan_path, "--resume"):
            raise SpecError("--resume", f"{folder} holds no {PLAN_FILE} to resume; run without --resume first", str(folder))
        try:
            document = json.loads(plan_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            document = None
        stored = document.get("plan") if isinstance(document, dict) else None
        if not isinstance(stored, dict):
            raise SpecError("--resume", f"{plan_path} is not a sweep plan rftc wrote", str(plan_path))
        if stored != json.loads(json.dumps(plan)):
            changed = sorted(k for k in set(stored) | set(plan) if stored.get(k) != json.loads(json.dumps(plan)).get(k))
            raise SpecError("--resume", f"{folder} holds another sweep (differs in {', '.join(changed)}); use a new --output or --force", str(folder))
        return
    for path in (plan_path, runs_path, folder / SUMMARY_FILE):
        if path.exists() and not force:
            what = "a sweep" if is_generated(plan_path) else "files rftc did not write"
            raise SpecError("--output", f"holds {what}; pass --resume to continue it or --force to start again", str(path))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        plan_path.write_text(json.dumps({"rftc": BANNER_MARK, "plan": plan}, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:  # /proc/version/x: NotADirectoryError was exit 3 (attack round 2)
        raise SpecError("--output", f"cannot be written ({exc.strerror or exc})", str(folder)) from None
