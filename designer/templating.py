"""The one cached Jinja2 environment over the templates shipped in the wheel."""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from pathlib import Path

import jinja2


def template_dir() -> Path:
    """Folder of the ``*.jinja`` templates (``templates/`` in a checkout, packaged in a wheel)."""
    return Path(str(files("rftc.templates")))


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """Jinja2's own cache of compiled templates, in its per-user folder of the temp dir
    (checked to be this user's, mode 0700; an entry is used only for the same source):
    compiling rftc's templates costs a build ~0.3 s, loading them ~0.01 s. None, and
    compiling every time, where that folder cannot be had."""
    try:
        return jinja2.FileSystemBytecodeCache()
    except (OSError, RuntimeError):
        return None


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(template_dir()),
        bytecode_cache=_bytecode_cache(),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(template_name: str, **context: object) -> str:
    return environment().get_template(template_name).render(**context)
