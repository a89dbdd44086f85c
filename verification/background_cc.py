"""A compiler run in the background whose result any process can wait for.

``rftc build`` starts its compiles (the plant's C, the reference loops) as soon as the
design is certified and forks its workers without waiting for them: a worker that needs
one waits then, on files, since it cannot wait on its parent's child. The compiler writes
``OUT.part``; a shell moves it to ``OUT`` only when the compile succeeded, and writes
``OUT.failed`` (with the compiler's messages in ``OUT.err``) when it did not, so ``OUT``
existing means the whole file is there.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from rftc.designer.errors import CheckFailed

WAIT_LIMIT = 600.0  # s: a compile of rftc's own C that takes longer has hung
_POLL = 0.002  # s between two looks at the files, for a process that is not the starter

_SCRIPT = 'if "$@" 2>"$0.err"; then mv "$0.part" "$0"; else touch "$0.failed"; fi'


class BackgroundCompile:
    """``cmd -o OUT`` started now (``cmd`` the compiler and its arguments, without ``-o``)."""

    def __init__(self, cmd: list[str], out: Path, what: str) -> None:
        self.out, self.what, self.owner = out, what, os.getpid()
        args = ["sh", "-c", _SCRIPT, str(out), *cmd, "-o", f"{out}.part"]
        self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def wait(self) -> Path:
        """``OUT`` once the compile succeeded; a CheckFailed with its first error line if not."""
        if self._proc is not None and self.owner == os.getpid():
            self._proc.wait()
            self._proc = None
        failed = Path(f"{self.out}.failed")
        deadline = time.monotonic() + WAIT_LIMIT
        while not self.out.exists() and not failed.exists():
            if time.monotonic() > deadline:
                raise CheckFailed(f"{self.what}: the compiler did not finish in {WAIT_LIMIT:g} s")
            time.sleep(_POLL)
        if failed.exists():
            err = Path(f"{self.out}.err")
            lines = err.read_text(errors="replace").splitlines() if err.exists() else []
            errors = [ln for ln in lines if "error" in ln] or lines or ["(no output)"]
            raise CheckFailed(f"{self.what} does not compile: {errors[0]}")
        return self.out


_ROOTS: dict[str, Path] = {}


def process_folder(prefix: str) -> Path:
    """This process's temporary folder for compiles of one kind (``prefix``), made on first
    use and removed when the process exits."""
    if prefix not in _ROOTS:
        root = Path(tempfile.mkdtemp(prefix=prefix))
        atexit.register(shutil.rmtree, root, True)  # forked workers leave by os._exit: only the owner removes it
        _ROOTS[prefix] = root
    return _ROOTS[prefix]
