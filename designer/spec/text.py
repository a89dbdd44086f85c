"""The text of a spec before TOML sees it: bounded in size, nesting and key length.

tomllib recurses once per nested array or inline table (a few hundred levels exhaust
Python's stack) and its cost grows with the square of a dotted key's length (10,000
parts take 2 s and 400 MB). A spec needs three levels and keys of three parts, so the
bounds below are far from any real spec and keep every malformed one cheap.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from rftc.designer.errors import SpecError

MAX_BYTES = 1 << 20  # the bundled example is 2.4 kB
MAX_NESTING = 32  # arrays and inline tables inside one another
MAX_KEY_PARTS = 32  # parts of one dotted key or [table.header]


def read_spec_bytes(path: str | Path) -> bytes:
    """At most MAX_BYTES of ``path``; /dev/zero or a huge file fails fast with SpecError."""
    p = Path(path)
    try:
        # opened without blocking: a FIFO with no writer would block the open itself
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as handle:
            mode = os.fstat(fd).st_mode
            if stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
                raise SpecError("SPEC", "must be a file, not a FIFO or a socket", str(p))
            os.set_blocking(fd, True)
            raw = handle.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise SpecError("SPEC", "file does not exist", str(p)) from None
    except IsADirectoryError:
        raise SpecError("SPEC", "is a folder, not a file", str(p)) from None
    except OSError as exc:
        raise SpecError("SPEC", "cannot be read", f"{p}: {exc.strerror}") from None
    if len(raw) > MAX_BYTES:
        raise SpecError("SPEC", f"must be at most {MAX_BYTES} bytes (1 MiB)", str(p))
    return raw


def read_spec_text(path: str | Path) -> str:
    """The spec at ``path`` as text: bounded in size and UTF-8, else SpecError."""
    raw = read_spec_bytes(path)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("SPEC", "must be UTF-8 text", str(path)) from None


_PLAIN = re.compile(r"[^\"'#\n\[\]{}.=,]+")


def _string_end(text: str, i: int) -> int:
    """Index just past the TOML string starting at ``text[i]`` (a quote)."""
    quote = text[i]
    if text.startswith(quote * 3, i):
        j = i + 3
        while True:
            k = text.find(quote * 3, j)
            if k < 0:
                return len(text)
            if quote == '"' and _escaped(text, k):
                j = k + 1
                continue
            k += 3
            extra = 0  # up to two more quotes belong to the content: """a"""" ends in a"
            while extra < 2 and k < len(text) and text[k] == quote:
                k, extra = k + 1, extra + 1
            return k
    j = i + 1
    while j < len(text) and text[j] not in (quote, "\n"):
        j += 2 if quote == '"' and text[j] == "\\" else 1
    return j + 1 if j < len(text) and text[j] == quote else j


def _escaped(text: str, k: int) -> bool:
    slashes = 0
    while k - slashes - 1 >= 0 and text[k - slashes - 1] == "\\":
        slashes += 1
    return slashes % 2 == 1


def structure(text: str) -> tuple[int, int]:
    """(deepest nesting of arrays and inline tables, most parts of one key) of a TOML text.

    Exact for valid TOML; on invalid TOML it returns some numbers and tomllib reports the
    error. Strings and comments are skipped, so brackets and dots inside them do not count.
    """
    stack: list[str] = []
    deepest, longest = 0, 0
    in_key, in_header, line_start = True, False, True
    parts = 1
    i, end = 0, len(text)
    while i < end:
        plain = _PLAIN.match(text, i)  # a run of characters that change nothing counted
        if plain:
            line_start = line_start and not plain.group().strip(" \t\r")
            i = plain.end()
            continue
        c = text[i]
        if c in "\"'":
            i = _string_end(text, i)
            line_start = False
            continue
        if c == "#":
            nl = text.find("\n", i)
            i = end if nl < 0 else nl
            continue
        if c == "\n":
            if not stack:
                in_key, in_header, line_start, parts = True, False, True, 1
            i += 1
            continue
        if in_header:
            if c == ".":
                parts += 1
                longest = max(longest, parts)
            elif c == "]":
                in_header = False
            i += 1
            continue
        if not stack and line_start and c == "[":
            in_header, in_key, parts = True, False, 1
            i += 2 if text.startswith("[[", i) else 1
            line_start = False
            continue
        line_start = False
        if in_key:
            if c == ".":
                parts += 1
                longest = max(longest, parts)
            elif c == "=":
                in_key, parts = False, 1
            elif c == "}" and stack:  # an empty inline table {}
                stack.pop()
                in_key = False
        elif c in "[{":
            stack.append(c)
            deepest = max(deepest, len(stack))
            if c == "{":
                in_key, parts = True, 1
        elif c in "]}":
            if stack:
                stack.pop()
        elif c == "," and stack and stack[-1] == "{":
            in_key, parts = True, 1
        i += 1
    return deepest, max(longest, 1)


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """tomllib.loads within the bounds above; every failure is a one-line SpecError."""
    deepest, longest = structure(text)
    if deepest > MAX_NESTING:
        raise SpecError(where, f"must not nest arrays or inline tables more than {MAX_NESTING} deep", deepest)
    if longest > MAX_KEY_PARTS:
        raise SpecError(where, f"must not have a key of more than {MAX_KEY_PARTS} dotted parts", longest)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(where, "is not valid TOML", str(exc)) from None
    except ValueError as exc:  # an integer beyond Python's 4300-digit conversion limit
        if "digits" in str(exc):
            raise SpecError(where, "holds an integer of more than 4300 digits") from None
        raise SpecError(where, "is not valid TOML", str(exc)) from None
    except RecursionError:  # a backstop: structure() bounds the nesting well below this
        raise SpecError(where, "nests too deeply to parse") from None
