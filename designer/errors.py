"""The exception tree of rftc and the exit code each kind maps to.

Every error a user can cause derives from :class:`RftcError`; the CLI turns it into one
line on stderr and the exit code below, never a traceback.
"""

from __future__ import annotations

from pathlib import PurePath

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3


class RftcError(Exception):
    """Base of every error rftc reports to a user."""

    exit_code = EXIT_INTERNAL


class SpecError(RftcError, ValueError):
    """The spec (or a command-line argument) breaks a rule; the message names the field."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, field: str, rule: str, value: object = None) -> None:
        self.field = field
        self.rule = rule
        self.value = value
        shown = "" if value is None else f", got {_show(value)}"
        super().__init__(f"{field}: {rule}{shown}")

    def __reduce__(self) -> tuple[type[SpecError], tuple[str, str, object]]:
        # rebuilt from its fields, so that it survives the trip back from a worker process
        return (SpecError, (self.field, self.rule, self.value))


class CheckFailed(RftcError):
    """A check rftc makes on a well-formed input failed (not Hurwitz, C disagrees)."""

    exit_code = EXIT_CHECK_FAILED


def _show(value: object) -> str:
    """The value as the user can see it: a string as typed unless blanks at its ends or
    characters that do not print would hide something; then quoted with escapes. Long
    values are cut, except paths: a cut path would hide which file is meant."""
    if isinstance(value, PurePath):
        return str(value) if _plain(str(value)) else repr(str(value))
    text = value if isinstance(value, str) and _plain(value) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _plain(text: str) -> bool:
    return text != "" and text == text.strip() and text.isprintable()
