"""The host's C compiler: which one rftc runs, and the flags of a shared library of C.

Both the C harness (``cbuild``: the generated C under test) and the reference's compiled
loop (``reference_c``: CasADi's own C) compile with them, so they sit below both.
"""

from __future__ import annotations

import shutil

CC_FLAGS = ("-O2", "-std=c99", "-shared", "-fPIC")


def find_compiler() -> str | None:
    """The C compiler on PATH (cc, else gcc), or None."""
    return shutil.which("cc") or shutil.which("gcc")
