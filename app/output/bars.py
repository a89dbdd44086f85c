"""Progress bars on a terminal (tqdm), plain lines in a log.

On a terminal each long stage is a named tqdm bar (its counter starts where the work
already done left it and never goes back; tqdm's ETA smooths the recent rate, so the
start-up of a cluster or a compile does not inflate it for long). When stderr is not a
terminal (CI, a log file, a pipe) the commands keep their numbered lines, one per step,
which a log reader can grep. ``RFTC_PROGRESS=bars`` or ``lines`` forces either.
"""

from __future__ import annotations

import os
import sys
from typing import Any, TextIO


def on_terminal(stream: TextIO | None = None) -> bool:
    stream = stream or sys.stderr
    if not hasattr(stream, "isatty"):  # a callback's stream (a sub-step of a build's stage): lines
        return False
    forced = os.environ.get("RFTC_PROGRESS", "")
    if forced in ("bars", "lines"):
        return forced == "bars"
    return bool(stream.isatty())


def bar(total: int | None, desc: str, initial: int = 0, unit: str = "it", stream: TextIO | None = None) -> Any:
    """A tqdm bar named ``desc`` on ``stream`` (stderr), or None off a terminal."""
    if not on_terminal(stream):
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, initial=initial, unit=unit, file=stream or sys.stderr, dynamic_ncols=True, leave=True)
