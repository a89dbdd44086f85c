"""Writing files for the CLI: all or nothing, never over files rftc did not write.

Everything is computed and rendered before anything here runs. ``-o DIR`` may be any
folder the user can write (``.``, a mount point, a symlink to a folder); DIR's parent is
never written. The set is switched into DIR as ``file_set`` describes, so a failure or a
kill leaves DIR with the complete old or the complete new set. A file already in DIR that
does not carry rftc's banner is the user's: it is never overwritten without ``force``.
Every way DIR can be unusable is a SpecError (exit 2) naming DIR and the reason, raised
before anything is created. Modes follow the umask.
"""

from __future__ import annotations

import os
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rftc.designer.errors import SpecError
from rftc.designer.targets import BANNER_MARK
from rftc.output.file_set import Busy, install, is_switch_link, locked, recover_stale

_HEAD_BYTES = 512


def is_generated(path: Path) -> bool:
    """Whether ``path`` is a regular file whose head holds rftc's banner. Opened without
    blocking and checked before reading: a FIFO (or a device) named like a generated file
    is never read, so it cannot hang the check, and counts as a file rftc did not write."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        return BANNER_MARK.encode() in os.read(fd, _HEAD_BYTES)
    except OSError:
        return False
    finally:
        os.close(fd)


@dataclass(frozen=True)
class Target:
    """Where ``-o`` points: the real folder, and the folders to create for it (parents first)."""

    given: str
    real: Path
    missing: tuple[Path, ...]


def _unwritable(folder: Path) -> str | None:
    """Why rftc cannot create entries in ``folder``, or None when it can."""
    if os.access(folder, os.W_OK | os.X_OK):
        return None
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "it is on a read-only file system"
    except OSError:
        pass
    return "it is not writable by this user (permissions, or an immutable folder)"


def resolve_target(out_dir: str | Path, field: str = "--output") -> Target:
    """Check ``-o`` without touching anything: SpecError for every unusable DIR."""
    given = str(out_dir)
    if given == "":
        raise SpecError(field, "must not be empty (use . for the current folder)")
    path = Path(given)
    existing, missing = path, []
    while not os.path.lexists(existing):
        if existing.name == "..":
            raise SpecError(field, "must not go up (..) from a folder that does not exist", Path(given))
        missing.append(existing)
        existing = existing.parent
    if existing.is_symlink() and not existing.exists():
        raise SpecError(field, f"holds a symbolic link to a missing folder ({existing} -> {os.readlink(existing)}); create that folder first", Path(given))
    if not existing.is_dir():
        where = "must be a folder, not a file" if not missing else f"is inside {existing}, which is a file, not a folder"
        raise SpecError(field, where, Path(given))
    reason = _unwritable(existing)
    if reason:
        action = "cannot be written" if not missing else f"cannot be created in {existing}"
        raise SpecError(field, f"{action}: {reason}", Path(given))
    real = existing.resolve()
    made = tuple(real / m.relative_to(existing) for m in reversed(missing))
    return Target(given, made[-1] if made else real, made)


def check_target(out_dir: str | Path, names: list[str], force: bool, field: str = "--output") -> Target:
    """Raise SpecError, before anything is written, if DIR cannot take ``names``."""
    target = resolve_target(out_dir, field)
    root = target.real
    if target.missing:
        return target
    for name in names:
        path = root / name
        for parent in reversed(Path(name).parents[:-1]):
            folder = root / parent
            if folder.is_symlink():
                raise SpecError(field, "holds a symbolic link where rftc writes a folder", folder)
            if folder.exists() and not folder.is_dir():
                raise SpecError(field, "holds a file where rftc needs a folder", folder)
        if path.is_dir() and not path.is_symlink():
            raise SpecError(field, "holds a folder where rftc writes a file", path)
        if not force and os.path.lexists(path) and not (is_generated(path) or is_switch_link(path)):
            raise SpecError(field, "holds a file rftc did not generate; pass --force to overwrite it", path)
    return target


def _make(folders: tuple[Path, ...]) -> list[Path]:
    made: list[Path] = []
    try:
        for folder in folders:
            try:
                os.mkdir(folder)
                made.append(folder)
            except FileExistsError:
                pass  # another rftc made it first: the lock sorts out the rest
    except BaseException:
        _unmake(made)
        raise
    return made


def _unmake(made: list[Path]) -> None:
    for folder in reversed(made):
        try:
            os.rmdir(folder)
        except OSError:
            break


def write_files(out_dir: str | Path, files: dict[str, str | bytes], force: bool = False, field: str = "--output") -> list[Path]:
    """Write ``files`` (relative paths, text or bytes) into ``out_dir``; return the paths.

    ``out_dir`` and its missing parents are created. Another rftc writing to the same
    folder is waited for (up to ``file_set.LOCK_WAIT_S``); what a killed run left there
    is recovered first. Raises SpecError (exit 2) when DIR cannot take the files.
    """
    names = sorted(files)
    blobs = {n: c if isinstance(c, bytes) else c.encode("utf-8") for n, c in files.items()}
    for _attempt in range(5):
        target = check_target(out_dir, names, force, field)
        made: list[Path] = []
        try:
            made = _make(target.missing)
            with locked(target.real) as held:
                if held:
                    try:
                        recover_stale(target.real)
                        check_target(out_dir, names, force, field)
                        install(target.real, blobs)
                    except BaseException:
                        _unmake(made)  # still under the lock: no other writer is inside yet
                        raise
                    return [Path(out_dir) / name for name in names]
            # the folder went away while we waited (its maker failed and removed it): again
        except Busy as busy:
            raise SpecError(field, f"is being written by {busy.holder}; try again when it has finished", Path(target.given)) from None
        except OSError as exc:
            _unmake(made)
            raise SpecError(field, f"cannot be written ({exc.strerror or exc})", Path(target.given)) from None
    raise SpecError(field, "keeps being removed by another process while rftc waits to write it", Path(out_dir))


def write_new(path: Path, text: str, force: bool, field: str = "PATH") -> None:
    """Write one new file via a temporary file and a rename; its folder must exist."""
    try:
        if not path.parent.is_dir():
            raise SpecError(field, "must be in an existing folder", path.parent)
        if path.is_dir():
            raise SpecError(field, "is a folder", path)
        exists = os.path.lexists(path)
    except OSError as exc:  # a name too long for the file system, a loop of links
        raise SpecError(field, f"cannot be written ({exc.strerror or exc})", path) from None
    if exists and not force:
        raise SpecError(field, "exists already; pass --force to overwrite", path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes it private
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise SpecError(field, f"cannot be written ({exc.strerror or exc})", path) from None
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise


def count_files(n: int) -> str:
    """``1 file``, ``3 files``: how a command says what it wrote."""
    return f"{n} file{'' if n == 1 else 's'}"
