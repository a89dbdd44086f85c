"""A strict reader of one TOML table: every key must be known, every value checked.

Each accessor names the dotted field in its error, so the spec parser never builds a
message by hand. ``finish()`` rejects the keys nobody asked for.
"""

from __future__ import annotations

import difflib
from fractions import Fraction
from typing import Any, Literal, overload

from rftc.designer.errors import SpecError
from rftc.designer.numbers import parse_number


class Table:
    """Read the keys of one table; raise SpecError on anything unexpected."""

    def __init__(self, data: object, path: str) -> None:
        if not isinstance(data, dict):
            raise SpecError(path or "spec", "must be a table", type(data).__name__)
        self._data: dict[str, Any] = data
        self._path = path
        self._seen: set[str] = set()

    def field(self, key: str) -> str:
        return f"{self._path}.{key}" if self._path else key

    def has(self, key: str) -> bool:
        return key in self._data

    def raw(self, key: str, default: Any = ..., *, required: bool = True) -> Any:
        self._seen.add(key)
        if key in self._data:
            return self._data[key]
        if default is not ...:
            return default
        if required:
            raise SpecError(self.field(key), "is required" + self._hint(key))
        return None

    def _hint(self, key: str) -> str:
        near = difflib.get_close_matches(key, [k for k in self._data if k not in self._seen], n=1)
        return f" (found {near[0]!r}: a misspelling?)" if near else ""

    @overload
    def table(self, key: str, *, required: Literal[True] = ...) -> Table: ...
    @overload
    def table(self, key: str, *, required: bool) -> Table | None: ...

    def table(self, key: str, *, required: bool = True) -> Table | None:
        value = self.raw(key, required=required)
        return None if value is None else Table(value, self.field(key))

    @overload
    def number(self, key: str, default: Fraction | None = None, *, required: Literal[True] = ...) -> Fraction: ...
    @overload
    def number(self, key: str, default: Fraction | None = None, *, required: bool) -> Fraction | None: ...

    def number(self, key: str, default: Fraction | None = None, *, required: bool = True) -> Fraction | None:
        self._seen.add(key)
        if key not in self._data:
            if default is not None or not required:
                return default
            raise SpecError(self.field(key), "is required" + self._hint(key))
        return parse_number(self._data[key], self.field(key))

    def integer(self, key: str, *, minimum: int, maximum: int | None = None) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(self.field(key), "must be an integer", value)
        if value < minimum or (maximum is not None and value > maximum):
            bound = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise SpecError(self.field(key), f"must be an integer {bound}", value)
        return value

    def string(self, key: str, default: str | None = None, *, choices: tuple[str, ...] = ()) -> str:
        value = self.raw(key, default if default is not None else ...)
        if not isinstance(value, str):
            raise SpecError(self.field(key), "must be a string", value)
        if choices and value not in choices:
            raise SpecError(self.field(key), f"must be one of {', '.join(choices)}", value)
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise SpecError(self.field(key), "must be true or false", value)
        return value

    @overload
    def array(self, key: str, *, required: Literal[True] = ...) -> list[Any]: ...
    @overload
    def array(self, key: str, *, required: bool) -> list[Any] | None: ...

    def array(self, key: str, *, required: bool = True) -> list[Any] | None:
        value = self.raw(key, required=required)
        if value is None:
            return None
        if not isinstance(value, list):
            raise SpecError(self.field(key), "must be an array", value)
        return value

    def finish(self) -> None:
        unknown = sorted(set(self._data) - self._seen)
        if unknown:
            known = ", ".join(sorted(self._seen)) or "none"
            raise SpecError(self.field(unknown[0]), f"is not a known key (known here: {known})")
