"""Replace a set of files inside a folder so that a reader always sees all old or all new.

A kill at any instant (SIGKILL, power to the process) must leave DIR holding the complete
old set or the complete new set. POSIX renames one name at a time, so the switch goes
through one symbolic link that every file of the set briefly resolves through::

    DIR/.rftc-staging-PID-XXXX/   on DIR's own file system (no EXDEV, no write to DIR's parent)
        new/…                     the new files, fully written
        old/…                     hard links to (or copies of) the files they replace
        current -> old            the switch
        journal.json              the files and new folders, written before DIR is touched

    1. each DIR/f becomes a link to .rftc-staging-…/current/f    (content: still old)
    2. current -> new, one rename                                (content: new, all at once)
    3. each DIR/f becomes the regular file new/f                 (content: still new)
    4. the staging folder is removed

Before step 2 every DIR/f resolves to its old content (a file new in this set is a
dangling link, i.e. absent); from step 2 on, to its new content. Recovery is the same
for every state: replace each link of the journal by the file ``current`` points at
(or remove it when that file does not exist), then remove the staging folder. It runs
when a step fails in-process and, for a killed run, the next time rftc writes to DIR.

Concurrent writers are serialised by ``flock`` on DIR itself (no lock file is left);
stale staging folders are recovered only while holding that lock.
"""

from __future__ import annotations

import errno
import json
import os
import secrets
import shutil
import signal
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from rftc.verification.harness.files import write_tree

STAGING_PREFIX = ".rftc-staging-"
#: Tests only: SIGKILL this process just before its K-th rename (K = 1, 2, ...).
FAULT_ENV = "RFTC_TEST_KILL_BEFORE_RENAME"
LOCK_WAIT_S = 60.0  # another writer holds the lock only while it moves files


class Busy(Exception):
    """DIR is locked by another process for longer than LOCK_WAIT_S; ``holder`` names it."""

    def __init__(self, holder: str) -> None:
        super().__init__(holder)
        self.holder = holder


class _Renamer:
    """os.replace with the test fault hook: every rename of the switch goes through here."""

    def __init__(self) -> None:
        raw = os.environ.get(FAULT_ENV, "")
        self.kill_at = int(raw) if raw.isdigit() else 0
        self.count = 0

    def __call__(self, src: Path, dst: Path) -> None:
        self.count += 1
        if self.count == self.kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        os.replace(src, dst)


def _holder(folder: Path) -> str:
    pids = sorted({p.name[len(STAGING_PREFIX) :].split("-")[0] for p in folder.glob(STAGING_PREFIX + "*")})
    return f"another rftc (pid {', '.join(pids)})" if pids else "another process"


@contextmanager
def locked(folder: Path) -> Iterator[bool]:
    """Hold an exclusive flock on ``folder``; yield False if the folder was replaced meanwhile."""
    import fcntl  # POSIX only: imported here so that rftc's other commands load anywhere

    fd = os.open(folder, os.O_RDONLY)
    try:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise Busy(_holder(folder)) from None
                time.sleep(0.05)
        try:
            now = os.stat(folder)
        except FileNotFoundError:
            yield False
            return
        held = os.fstat(fd)
        yield (now.st_dev, now.st_ino) == (held.st_dev, held.st_ino)
    finally:
        os.close(fd)  # releases the lock


def _link_text(staging: Path, name: str) -> str:
    """What DIR/name holds during the switch: a relative link through ``current``."""
    depth = name.count("/")
    return "/".join([".."] * depth + [staging.name, "current", name])


def is_switch_link(path: Path) -> bool:
    """True for a link a killed switch left (``../.rftc-staging-…/current/…``): rftc's own."""
    if not path.is_symlink():
        return False
    parts = [p for p in os.readlink(path).split("/") if p != ".."]
    return len(parts) > 2 and parts[0].startswith(STAGING_PREFIX) and parts[1] == "current"


def _keep_old(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError as exc:  # no hard links here (some FUSE, vfat, other owner): copy
        if exc.errno not in (errno.EPERM, errno.EXDEV, errno.EMLINK, errno.ENOTSUP, errno.EACCES):
            raise
        shutil.copy2(src, dst, follow_symlinks=False)


def _folders_to_make(root: Path, names: list[str]) -> list[str]:
    """Relative folders the set needs that do not exist yet, parents first."""
    wanted = {str(parent) for name in names for parent in Path(name).parents if str(parent) != "."}
    return sorted((d for d in wanted if not (root / d).exists()), key=lambda d: (d.count("/"), d))


def install(root: Path, files: Mapping[str, bytes]) -> None:
    """Replace ``files`` (relative paths) in the existing folder ``root``; caller holds the lock."""
    rename = _Renamer()
    names = sorted(files)
    staging = root / f"{STAGING_PREFIX}{os.getpid()}-{secrets.token_hex(4)}"
    os.mkdir(staging)
    try:
        write_tree(staging / "new", files)  # modes follow the umask
        for name in names:
            if os.path.lexists(root / name):
                _keep_old(root / name, staging / "old" / name)
        os.symlink("old", staging / "current")
        made = _folders_to_make(root, names)
        (staging / "journal.tmp").write_text(json.dumps({"files": names, "folders": made}))
        rename(staging / "journal.tmp", staging / "journal.json")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)  # DIR itself is untouched so far
        raise
    try:
        for folder in made:
            os.mkdir(root / folder)
        (staging / "links").mkdir()
        for i, name in enumerate(names):
            os.symlink(_link_text(staging, name), staging / "links" / str(i))
            rename(staging / "links" / str(i), root / name)
        os.symlink("new", staging / "next")
        rename(staging / "next", staging / "current")
    finally:
        recover(root, staging, rename)  # pre-switch: back to old; post-switch: forward to new


def recover(root: Path, staging: Path, rename: _Renamer | None = None) -> None:
    """Settle ``staging`` into ``root``: every link of its journal becomes the file the
    switch points at, then the staging folder goes. Idempotent; a kill inside it is safe."""
    move = rename or _Renamer()
    journal = staging / "journal.json"
    if journal.is_file():
        try:
            record = json.loads(journal.read_text())
            side = os.readlink(staging / "current")
            trusted = side in ("old", "new") and all(_inside(name) for name in [*record["files"], *record["folders"]])
        except (OSError, ValueError, KeyError, TypeError):
            trusted = False
        if not trusted:
            return  # not a journal this code wrote: touch nothing, not even the staging folder
        for name in record["files"]:
            target = root / name
            if os.path.islink(target) and os.readlink(target) == _link_text(staging, name):
                source = staging / side / name
                if os.path.lexists(source):
                    move(source, target)
                else:
                    os.unlink(target)
        if side == "old":
            for folder in reversed(record["folders"]):
                try:
                    os.rmdir(root / folder)
                except OSError:
                    pass  # not empty: something else lives there now
    shutil.rmtree(staging, ignore_errors=True)


def _inside(name: object) -> bool:
    """A relative path that stays inside the folder (what write_tree accepts)."""
    return isinstance(name, str) and name != "" and not name.startswith("/") and ".." not in name.split("/")


def recover_stale(root: Path) -> int:
    """Recover what killed runs left in ``root``; the caller holds the lock. Returns how many."""
    stale = [p for p in root.glob(STAGING_PREFIX + "*") if p.is_dir() and not p.is_symlink()]
    for staging in stale:
        recover(root, staging)
    return len(stale)
