"""rftc as a separate process, for what an in-process call cannot show: signals, pipes,
devices, other users, mounts and concurrent runs."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

#: the installed entry point, run by this interpreter
RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]
#: no .pyc writes: a strace of rftc then sees only rftc's own file operations
QUIET_ENV = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
STAGING = ".rftc-staging-"


def snapshot(folder: Path) -> dict[str, bytes]:
    """What a reader sees in ``folder``: every file a walk reaches, symbolic links followed,
    dangling ones absent, rftc's staging folders aside."""
    seen = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = [d for d in dirnames if not d.startswith(STAGING)]
        for name in filenames:
            path = Path(dirpath) / name
            with contextlib.suppress(FileNotFoundError):
                seen[path.relative_to(folder).as_posix()] = path.read_bytes()
    return seen


def leftovers(folder: Path) -> list[str]:
    """Staging folders and symbolic links under ``folder``: a settled output has none."""
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            if name.startswith(STAGING) or path.is_symlink():
                out.append(path.relative_to(folder).as_posix())
    return out


def run_unprivileged(argv: list[str], cwd: Path) -> tuple[int, str]:
    """``rftc.cli.main(argv)`` in ``cwd`` as a user whom file permissions bind.

    As root, a forked child drops to ``nobody`` with os.setuid (rftc is imported before,
    since the interpreter's own files may not be readable by nobody); otherwise the
    current user already is such a user. Returns (exit code, stderr).
    """
    from rftc.cli import main

    if os.geteuid() != 0:
        err = io.StringIO()
        old = Path.cwd()
        os.chdir(cwd)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                return main(argv), err.getvalue()
        finally:
            os.chdir(old)
    import pwd

    try:
        nobody = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("running as root and there is no user nobody to drop to")
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never return into pytest
        code = 99
        try:
            os.close(read)
            os.chdir(cwd)
            os.setgroups([])
            os.setgid(nobody.pw_gid)
            os.setuid(nobody.pw_uid)
            err = io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = main(argv)
            os.write(write, err.getvalue().encode())
        except BaseException as exc:  # noqa: BLE001 - report anything to the parent
            os.write(write, f"child failed: {exc!r}".encode())
        finally:
            os._exit(code)
    os.close(write)
    chunks = []
    while chunk := os.read(read, 65536):
        chunks.append(chunk)
    os.close(read)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), b"".join(chunks).decode()


def owned_by_unprivileged(path: Path) -> None:
    """Make ``path`` belong to the user run_unprivileged runs as."""
    if os.geteuid() == 0:
        import pwd

        nobody = pwd.getpwnam("nobody")
        os.chown(path, nobody.pw_uid, nobody.pw_gid)


@contextlib.contextmanager
def tmpfs(path: Path, options: str) -> Iterator[Path]:
    """A tmpfs mounted at ``path`` (root only; skips elsewhere with the reason)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    path.mkdir(exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "rftc-test", str(path)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def remount(path: Path, options: str) -> None:
    subprocess.run(["mount", "-o", f"remount,{options}", str(path)], check=True, capture_output=True)
