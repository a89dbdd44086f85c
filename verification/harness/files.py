"""The one helper that writes a tree of files: ``write_tree(folder, {relative path: content})``.

The lowest layer that writes files is this one (designer does no I/O): the C driver and
plant for compilation, and above it the pipeline's temporary C folders, the atomic
writer of the CLI (``rftc.output.writer``, which stages through this), the bench and the tests.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path, PurePosixPath


def write_tree(folder: Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write each relative path under ``folder`` (created with its subfolders); return the paths.

    Text is written as UTF-8 exactly as given (no newline translation), bytes as they are.
    A path that is absolute or climbs out of ``folder`` is a ValueError: callers build
    these names, so such a path is a bug, not user input.
    """
    written = []
    for name in sorted(files):
        rel = PurePosixPath(name)
        if rel.is_absolute() or ".." in rel.parts or not rel.parts:
            raise ValueError(f"write_tree: {name!r} is not a relative path inside the folder")
        target = folder.joinpath(*rel.parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        content = files[name]
        target.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
        written.append(target)
    return written
