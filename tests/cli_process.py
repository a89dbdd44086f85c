"""rftc as a separate process, for what an in-process call cannot show: signals, pipes,
devices, other users and concurrent runs."""

from __future__ import annotations

import sys

#: the installed entry point, run by this interpreter
RFTC = [sys.executable, "-c", "from rftc.cli import run; run()"]
