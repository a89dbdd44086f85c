"""Standard output that a reader who stops early or a full device cannot turn into a
traceback: ``rftc design --json | head -1`` ends quietly with the command's own exit
code; ``rftc design > /dev/full`` is exit 2 with one line naming stdout and the reason.
"""

from __future__ import annotations

import errno
import io
import os
from collections.abc import Callable
from typing import TextIO


def reserve_standard_descriptors() -> None:
    """Point a closed descriptor 0, 1 or 2 at /dev/null, so that no file rftc opens later
    gets it (a file on descriptor 1 would receive what a child process prints)."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            devnull = os.open(os.devnull, os.O_RDWR)
            if devnull != fd:
                os.dup2(devnull, fd)
                os.close(devnull)


def silence(stream: TextIO) -> None:
    """Point ``stream``'s descriptor at /dev/null, so the interpreter's last flush at exit
    cannot fail a second time (and print "Exception ignored")."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):
        return  # not a real descriptor (a test's capture): nothing will flush it at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


class GuardedStdout(io.TextIOBase):
    """Wraps sys.stdout: after a closed pipe or a write error, further output is dropped.

    ``error`` holds the first error other than a closed pipe (ENOSPC, EIO, ...), for the
    CLI to report once the command has finished.
    """

    def __init__(self, inner: TextIO | None) -> None:
        super().__init__()
        self.inner = inner if inner is not None else io.StringIO()
        self.stopped = False
        self.error: OSError | None = None
        if inner is None:  # started with stdout closed (``rftc design >&-``): Python sets it to None
            self.error = OSError(errno.EBADF, "it is closed")
            self.stopped = True

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self._guard(lambda: self.inner.write(text))
        return len(text)

    def flush(self) -> None:
        self._guard(self.inner.flush)

    def _guard(self, action: Callable[[], object]) -> None:
        if self.stopped:
            return
        try:
            action()
        except BrokenPipeError:
            self._stop()
        except OSError as exc:
            self.error = exc
            self._stop()

    def _stop(self) -> None:
        self.stopped = True
        silence(self.inner)
