"""Writing files atomically: render everything first, then move into place."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from designer.errors import SpecError


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def refuse_existing(path: Path, field: str, force: bool) -> None:
    if path.exists() and not force:
        raise SpecError(field, "exists already; pass --force to overwrite", str(path))
