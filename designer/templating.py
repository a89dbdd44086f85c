"""The one cached Jinja2 environment over the templates shipped in the wheel."""

from __future__ import annotations

from functools import lru_cache
from importlib.resources import files
from pathlib import Path

import jinja2


def template_dir() -> Path:
    """Folder of the ``*.jinja`` templates (``templates/`` in a checkout, packaged in a wheel)."""
    return Path(str(files("rftc.templates")))


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(template_dir()),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(template_name: str, **context: object) -> str:
    return environment().get_template(template_name).render(**context)
