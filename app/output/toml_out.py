"""Write spec data (what ``tomllib`` reads) back as TOML, with comments on chosen keys.

Only the shapes a spec holds: strings, integers, floats, booleans, lists of those or of
tables, and tables. A table inside a top-level table is written inline
(``poles = { bandwidth = 60 }``), as the bundled example writes it, so a spec keeps its
shape; a top-level table is a ``[section]``. Strings are written with TOML's basic
escapes, so whatever the reader gave back reads back the same.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

_ESCAPES = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(key: str) -> str:
    bare = key and all(c.isalnum() or c in "-_" for c in key) and key.isascii()
    return key if bare else _string(key)


def value(v: Any) -> str:
    """One TOML value (inline form for tables)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML cannot hold {v!r} here")
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {value(x)}" for k, x in v.items()) + " }" if v else "{}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps(data: Mapping[str, Any], comments: Mapping[str, str] | None = None, header: str = "") -> str:
    """``data`` as TOML; ``comments`` maps dotted keys (``observer.iota``) to a trailing comment."""
    comments = comments or {}
    lines = [f"# {ln}".rstrip() for ln in header.splitlines()] if header else []

    def line(path: str, key: str, v: Any) -> str:
        note = comments.get(path)
        return f"{_key(key)} = {value(v)}" + (f"  # {note}" if note else "")

    scalars = [(k, v) for k, v in data.items() if not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, Mapping)]
    if lines and (scalars or tables):
        lines.append("")
    lines += [line(k, k, v) for k, v in scalars]
    for name, table in tables:
        lines += ["", f"[{_key(name)}]"]
        lines += [line(f"{name}.{k}", k, v) for k, v in table.items()]
    return "\n".join(lines) + "\n"
