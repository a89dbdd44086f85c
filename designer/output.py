"""Writing a set of generated files into a folder: all or nothing, never over foreign files.

Everything is rendered before this is called; here the files go to a temporary folder
beside the target first and are then renamed into place, so a failure while writing
leaves the target as it was. A file already in the target that does not carry rftc's
banner is the user's: it is never overwritten without ``force``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from designer.codegen import BANNER_MARK
from designer.errors import SpecError

_HEAD_BYTES = 512


def is_generated(path: Path) -> bool:
    try:
        with path.open("rb") as handle:
            return BANNER_MARK.encode() in handle.read(_HEAD_BYTES)
    except OSError:
        return False


def check_target(out_dir: Path, names: list[str], force: bool, field: str = "--output") -> None:
    """Raise SpecError, before anything is written, if writing would clobber foreign files."""
    if out_dir.exists() and not out_dir.is_dir():
        raise SpecError(field, "must be a folder, not a file", str(out_dir))
    if force:
        return
    for name in names:
        target = out_dir / name
        if target.is_dir() or (target.exists() and not is_generated(target)):
            raise SpecError(field, "holds a file rftc did not generate; pass --force to overwrite it", str(target))


def write_files(out_dir: Path, files: dict[str, str | bytes], force: bool = False) -> list[Path]:
    """Write ``files`` (relative paths, text or bytes) into ``out_dir``; return the paths.

    ``out_dir`` is created if missing; subfolders named in the keys are created too.
    """
    check_target(out_dir, sorted(files), force)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        for name in sorted(files):
            target = staging / name
            target.parent.mkdir(parents=True, exist_ok=True)
            content = files[name]
            target.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
        if not out_dir.exists():
            os.replace(staging, out_dir)
        else:
            for name in sorted(files):
                (out_dir / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(staging / name, out_dir / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out_dir / name for name in sorted(files)]
