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
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from rftc.designer.errors import SpecError
from rftc.designer.targets import BANNER_MARK
from rftc.output import is_generated

PLAN_FILE, RUNS_FILE, SUMMARY_FILE = "sweep.json", "runs.csv", "summary.json"
BOOL_COLUMNS = frozenset({"stable", "diverged", "certified"})
INT_COLUMNS = frozenset({"point", "realisation", "seed", "samples", "noise_seed"})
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


def _line(columns: Sequence[str], row: dict[str, object]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([format_value(row[c]) for c in columns])
    return buf.getvalue()


class RunStore:
    """``runs.csv`` opened for appending; :meth:`done` says which runs it already holds."""

    def __init__(self, folder: Path, columns: Sequence[str], resume: bool) -> None:
        self.path = folder / RUNS_FILE
        self.columns = tuple(columns)
        self.rows: list[dict[str, object]] = []
        if resume and self.path.is_file():
            self.rows = self._read_and_repair()
        else:
            self.path.write_text(_line(self.columns, dict(zip(self.columns, self.columns))))
        self._handle = self.path.open("a", encoding="utf-8", newline="")

    def _read_and_repair(self) -> list[dict[str, object]]:
        raw = self.path.read_bytes()
        complete = raw[: raw.rfind(b"\n") + 1]  # a line cut by a kill has no newline yet
        if len(complete) != len(raw):
            with self.path.open("r+b") as handle:
                handle.truncate(len(complete))
        reader = csv.reader(io.StringIO(complete.decode("utf-8")))
        header = next(reader, None)
        if header is None:
            self.path.write_text(_line(self.columns, dict(zip(self.columns, self.columns))))
            return []
        if tuple(header) != self.columns:
            raise SpecError("--resume", f"{self.path} has other columns than this sweep writes", ",".join(header))
        return [{c: parse_value(c, v) for c, v in zip(header, line)} for line in reader if line]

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
    if folder.exists() and not folder.is_dir():
        raise SpecError("--output", "must be a folder, not a file", str(folder))
    plan_path, runs_path = folder / PLAN_FILE, folder / RUNS_FILE
    if resume:
        if not plan_path.is_file():
            raise SpecError("--resume", f"{folder} holds no {PLAN_FILE} to resume; run without --resume first", str(folder))
        try:
            stored = json.loads(plan_path.read_text(encoding="utf-8"))["plan"]
        except (OSError, ValueError, KeyError):
            raise SpecError("--resume", f"{plan_path} is not a sweep plan rftc wrote", str(plan_path)) from None
        if stored != json.loads(json.dumps(plan)):
            changed = sorted(k for k in set(stored) | set(plan) if stored.get(k) != json.loads(json.dumps(plan)).get(k))
            raise SpecError("--resume", f"{folder} holds another sweep (differs in {', '.join(changed)}); use a new --output or --force", str(folder))
        return
    for path in (plan_path, runs_path, folder / SUMMARY_FILE):
        if path.exists() and not force:
            what = "a sweep" if is_generated(plan_path) else "files rftc did not write"
            raise SpecError("--output", f"holds {what}; pass --resume to continue it or --force to start again", str(path))
    folder.mkdir(parents=True, exist_ok=True)
    plan_path.write_text(json.dumps({"rftc": BANNER_MARK, "plan": plan}, indent=2) + "\n", encoding="utf-8")
