"""Standard output that a reader who stops early or a full device cannot turn into a
traceback: ``rftc design --json | head -1`` ends quietly with the command's own exit
code; ``rftc design > /dev/full`` is exit 2 with one line naming stdout and the reason.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from typing import TextIO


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

    def __init__(self, inner: TextIO) -> None:
        super().__init__()
        self.inner = inner
        self.stopped = False
        self.error: OSError | None = None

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
