"""Writing files for the CLI: all or nothing, never over files rftc did not write.

Everything is computed and rendered before anything here runs; files go to a temporary
folder beside the target first and are then renamed into place. A file already in the
target that does not carry rftc's banner is the user's: it is never overwritten
without ``force``. Modes follow the umask (mkstemp/mkdtemp alone would make them private).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from rftc.designer.errors import SpecError
from rftc.designer.targets import BANNER_MARK
from rftc.verification.files import write_tree

_HEAD_BYTES = 512


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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
    for name in names:
        target = out_dir / name
        for parent in list(target.relative_to(out_dir).parents)[:-1]:
            if (out_dir / parent).exists() and not (out_dir / parent).is_dir():
                raise SpecError(field, "holds a file where rftc needs a folder", str(out_dir / parent))
        if target.is_dir():
            raise SpecError(field, "holds a folder where rftc writes a file", str(target))
        if not force and target.exists() and not is_generated(target):
            raise SpecError(field, "holds a file rftc did not generate; pass --force to overwrite it", str(target))


def write_files(out_dir: Path, files: dict[str, str | bytes], force: bool = False) -> list[Path]:
    """Write ``files`` (relative paths, text or bytes) into ``out_dir``; return the paths.

    ``out_dir`` is created if missing (then it appears whole, by one rename); otherwise
    each file is renamed into place, after every check has passed.
    """
    check_target(out_dir, sorted(files), force)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    mask = _umask()
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        for target in write_tree(staging, files):
            target.chmod(0o666 & ~mask)
        for folder in [staging, *(p for p in staging.rglob("*") if p.is_dir())]:
            folder.chmod(0o777 & ~mask)
        if not out_dir.exists():
            os.replace(staging, out_dir)
        else:
            for name in sorted(files):
                (out_dir / name).parent.mkdir(parents=True, exist_ok=True)
                os.replace(staging / name, out_dir / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [out_dir / name for name in sorted(files)]


def write_new(path: Path, text: str, force: bool, field: str = "PATH") -> None:
    """Write one new file via a temporary file and a rename; its folder must exist."""
    if not path.parent.is_dir():
        raise SpecError(field, "must be in an existing folder", str(path.parent))
    if path.is_dir():
        raise SpecError(field, "is a folder", str(path))
    if path.exists() and not force:
        raise SpecError(field, "exists already; pass --force to overwrite", str(path))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
