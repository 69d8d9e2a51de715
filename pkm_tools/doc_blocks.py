"""Generated blocks of the Markdown docs: the text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->`` is the generator's, the rest of the file is kept.

``make demo``, ``make study`` and ``make bench`` write their sections into docs/results.md,
docs/studies.md and docs/performance.md this way, and each its headline block into README.md.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["markers", "write_block", "link"]


def markers(name: str) -> tuple[str, str]:
    """The start and end markers of the block ``name``."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def write_block(path: str | Path, name: str, body: str) -> Path:
    """Replace the block ``name`` of ``path`` with ``body`` (appended, with its markers, where the
    file has none; the file is created where it does not exist)."""
    path = Path(path)
    start, end = markers(name)
    text = path.read_text() if path.exists() else ""
    block = f"{start}\n{body.strip(chr(10))}\n{end}"
    if start in text and end in text and text.index(start) < text.index(end):
        text = text[:text.index(start)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + ("\n\n" if text.strip() else "") + block + "\n"
    path.write_text(text)
    return path


def link(target: str | Path, from_file: str | Path) -> str:
    """``target`` as a relative link written in ``from_file`` (POSIX separators)."""
    rel = os.path.relpath(Path(target).resolve(), Path(from_file).resolve().parent)
    return rel.replace(os.sep, "/")
