"""The repository carries everything it needs: a clone anywhere, with nothing beside it, is complete.

* no tracked file refers to a path outside the repository (a developer's folder beside the
  clone, an absolute path of one machine);
* every document that is cited exists: relative links of the Markdown files (and their
  #anchors), and every mention of a ``docs/*.md``, ``tests/data/...`` or ``config/...`` file
  in any tracked text file;
* no test skips or xfails (a skip on a missing file would hide exactly what this checks).
"""
from __future__ import annotations

import ast
import os
import re
import subprocess
from functools import lru_cache
from pathlib import Path, PurePosixPath

ROOT = Path(__file__).resolve().parents[2]

# Folders that are never part of the sources (the venv, build trees, caches), for the walk
# used when the tree is not a git checkout (an unpacked archive).
_NOT_SOURCES = {"build", "install", "log", "__pycache__"}


@lru_cache(maxsize=1)
def tracked_files() -> tuple[str, ...]:
    """Paths (POSIX, relative to the root) of the repository's files: ``git ls-files`` in a
    checkout, else every file of the tree outside hidden and build folders."""
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True, timeout=60
        ).stdout.decode()
        files = [f for f in out.split("\0") if f]
        if files:
            return tuple(f for f in files if (ROOT / f).is_file())  # not the ones deleted in the work tree
    except (OSError, subprocess.SubprocessError):
        pass
    files = []
    for d, dirs, names in os.walk(ROOT):
        dirs[:] = [x for x in dirs if not x.startswith(".") and x not in _NOT_SOURCES and not x.endswith(".egg-info")]
        files += [Path(d, n).relative_to(ROOT).as_posix() for n in names]
    return tuple(sorted(files))


@lru_cache(maxsize=1)
def tracked_dirs() -> frozenset[str]:
    return frozenset(str(p) for f in tracked_files() for p in PurePosixPath(f).parents if str(p) != ".")


@lru_cache(maxsize=None)
def text_of(rel: str) -> str | None:
    """The file's text, or None for a binary file (NUL bytes or not UTF-8)."""
    data = (ROOT / rel).read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def text_files() -> list[tuple[str, str]]:
    return [(f, t) for f in tracked_files() if (t := text_of(f)) is not None]


def resolve(rel_from: str, target: str) -> str | None:
    """``target`` as written in file ``rel_from``, as a path relative to the root (None if it
    leaves the repository)."""
    parts: list[str] = []
    for part in PurePosixPath(rel_from).parent.joinpath(target).parts:
        if part == "..":
            if not parts:
                return None
            parts.pop()
        elif part not in (".", ""):
            parts.append(part)
    return "/".join(parts)


def exists(rel: str | None) -> bool:
    return rel is not None and (rel in set(tracked_files()) or rel in tracked_dirs())


# ------------------------------------------------------------------ (a) nothing outside


#: What a reference to a path outside the repository looks like.
OUTSIDE = re.compile(
    r"(?:\.\./)+shared\b"                                   # a folder beside the clone
    r"|parents\[\d+\]\s*/\s*[\"']shared[\"']"               # the same, built with pathlib
    r"|\bshared/(?:paper-notes|reference|papers|ros2-from-pypi|design-sketch|architecture-review)"
    r"|/work/(?:shared|main|wt)\b"                          # absolute paths of the development machine
)


def test_the_path_patterns_catch_what_they_are_for():
    """The scan below is only as good as its patterns: each kind of reference is caught."""
    s = "sha" + "red"  # split, so that this file does not match its own scan
    examples = [
        f"../{s}/reference/cases.json",
        f"../../{s}/paper-notes.md",
        f'Path(__file__).resolve().parents[2] / "{s}" / "reference"',
        f"see {s}/ros2-from-pypi.md",
        f"/work/{s}/papers/x.txt",
    ]
    for e in examples:
        assert OUTSIDE.search(e), e
    for fine in ("the shared venv", "shared by the cores' loaders", "ros-rmw-fastrtps-shared-cpp==9.3.3"):
        assert not OUTSIDE.search(fine), fine


def test_no_tracked_file_refers_to_a_path_outside_the_repository():
    bad = [
        f"{f}:{n}: {line.strip()[:120]}"
        for f, text in text_files()
        for n, line in enumerate(text.splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not bad, "references to paths outside the repository:\n" + "\n".join(bad)


# ------------------------------------------------------------------ (b) cited documents exist

_FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
_INLINE_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)
_SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")

#: Mentions of repository files in any text: docs/*.md, tests/data/..., config/... files.
_MENTION = re.compile(
    r"(?<![\w/.-])((?:\.\./)*(?:docs/[\w.-]+\.md|tests/data/[\w.-]+(?:/[\w.-]+)*|config/[\w.-]+(?:/[\w.-]+)*\.(?:ya?ml|rviz|json)))"
)


def github_anchors(markdown: str) -> set[str]:
    """The #anchors GitHub gives the headings of a Markdown text."""
    seen: dict[str, int] = {}
    out = set()
    for h in _HEADING.findall(_FENCE.sub("", markdown)):
        h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", h)  # a link in a heading counts by its text
        slug = re.sub(r"[^\w\- ]", "", h.replace("`", "").strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def markdown_links(text: str) -> list[str]:
    """Link targets of a Markdown text, outside code blocks and code spans."""
    return _LINK.findall(_INLINE_CODE.sub("", _FENCE.sub("", text)))


def test_the_link_and_anchor_parsers():
    md = "# Top\n\n## Control: what the Table 3 gains imply\n\n```\n[no](in/code.md)\n```\n" \
         "[a](other/x.md#top) `[no](span.md)` ![img](results/fig.png \"title\") [w](https://example.com)\n"
    assert markdown_links(md) == ["other/x.md#top", "results/fig.png", "https://example.com"]
    assert github_anchors(md) == {"top", "control-what-the-table-3-gains-imply"}
    assert resolve("docs/model.md", "../tests/" + "data/README.md") == "tests/data/README.md"  # split: no mention
    assert resolve("README.md", "../elsewhere/file.md") is None


def test_every_relative_markdown_link_resolves_to_a_tracked_file():
    bad = []
    for f, text in text_files():
        if not f.endswith(".md"):
            continue
        for target in markdown_links(text):
            if _SCHEME.match(target):
                continue  # a URL
            path, _, anchor = target.partition("#")
            rel = resolve(f, path) if path else f
            if not exists(rel):
                bad.append(f"{f}: ({target}) -> missing {rel or 'outside the repository'}")
            elif anchor and rel.endswith(".md") and rel in set(tracked_files()):
                if anchor not in github_anchors(text_of(rel) or ""):
                    bad.append(f"{f}: ({target}) -> no heading #{anchor} in {rel}")
    assert not bad, "broken links:\n" + "\n".join(bad)


def test_every_mentioned_document_and_data_file_exists():
    """A mention such as docs/install.md in a script, or config/robots/3prrr.yaml in a docstring,
    names a file of the repository (relative to the root, or to the file when it starts ../)."""
    bad = []
    for f, text in text_files():
        for n, line in enumerate(text.splitlines(), 1):
            for m in _MENTION.findall(line):
                m = m.rstrip(".")
                from_root = resolve("README.md", m)  # as seen from the root, normalised
                candidates = [resolve(f, m)] if m.startswith("../") else [from_root, resolve(f, m)]
                if not any(exists(c) for c in candidates):
                    bad.append(f"{f}:{n}: {m}")
    assert not bad, "mentioned files that do not exist:\n" + "\n".join(bad)


# ------------------------------------------------------------------ (c) no test skips

#: Names whose use makes a test skip or xfail (pytest, unittest).
_SKIP_NAMES = {"skip", "skipif", "xfail", "importorskip", "skipTest", "SkipTest", "skipUnless", "skipIf"}
#: (file, name) pairs allowed to use them, each with its reason.  Empty: no test may skip.
ALLOWED_SKIPS: dict[tuple[str, str], str] = {}


def skip_uses(source: str) -> list[tuple[int, str]]:
    """(line, name) of every use of a skip/xfail name in Python source (code only, not strings)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in _SKIP_NAMES:
            out.append((node.lineno, node.attr))
        elif isinstance(node, ast.Name) and node.id in _SKIP_NAMES:
            out.append((node.lineno, node.id))
        elif isinstance(node, ast.alias) and node.name in _SKIP_NAMES:
            out.append((getattr(node, "lineno", 0), node.name))
    return out


def test_the_skip_scan_finds_every_form():
    src = (
        "import pytest\nfrom pytest import importorskip\nfrom unittest import SkipTest\n"
        "pytestmark = pytest.mark.skipif(True, reason='x')\n"
        "@pytest.mark.xfail\ndef test_a():\n    pytest.skip('no file')\n"
        "def test_b(self):\n    self.skipTest('x')\n"
        "x = 'pytest.skip in a string is not a use'\n"
    )
    assert sorted(name for _, name in skip_uses(src)) == ["SkipTest", "importorskip", "skip", "skipTest", "skipif", "xfail"]


def test_no_test_skips_or_xfails():
    found = []
    for f in tracked_files():
        if f.startswith("tests/") and f.endswith(".py"):
            for line, name in skip_uses((ROOT / f).read_text()):
                if (f, name) not in ALLOWED_SKIPS:
                    found.append(f"{f}:{line}: {name}")
    assert not found, "tests that can skip or xfail (a fresh clone must run them all):\n" + "\n".join(found)
