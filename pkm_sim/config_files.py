"""The one way the package reads a configuration file (robot description, parameter file,
scenario): a regular file of at most :data:`MAX_CONFIG_BYTES`, UTF-8, and errors that
never quote the file.

Why: a file name can come from a user's command line, and before parameters naming files
were read-only, from any peer on the DDS domain.  ``Path.read_text`` blocks for ever on a
FIFO (the caller's thread, e.g. a node's parameter service, hangs), reads a device or a
huge file to the end, and PyYAML's error messages print the offending line of the file.
Here a FIFO, device, socket or folder is refused before it is opened, the size is checked
before and while reading, and a YAML error gives only its kind and line/column.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = ["MAX_CONFIG_BYTES", "read_config_text", "load_config_yaml", "check_config_file", "yaml_problem"]

#: bytes, the largest configuration file read (1 MiB; the bundled ones are below 4 KiB).
MAX_CONFIG_BYTES = 1 << 20

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _valid(limit: int) -> str:
    return f"valid: a regular file of at most {limit} bytes ({limit / (1 << 20):g} MiB)"


def _refuse_mode(what: str, p: Path, mode: int, limit: int) -> None:
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
    raise ConfigError(f"{what} {str(p)!r} is {kind}; {_valid(limit)}")


def _refuse_size(what: str, p: Path, size: int, limit: int) -> None:
    if size > limit:
        raise ConfigError(f"{what} {str(p)!r} has {size} bytes; {_valid(limit)}")


def check_config_file(path: str | os.PathLike, what: str = "file", limit: int = MAX_CONFIG_BYTES) -> Path:
    """``path`` as a Path if it is an existing regular file of at most ``limit`` bytes (else ConfigError).

    For files another program reads (a ``--params-file`` given to a node): the check opens nothing.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise ConfigError(f"{what} {str(p)!r} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r} cannot be read ({exc.strerror})") from None
    _refuse_mode(what, p, st.st_mode, limit)
    _refuse_size(what, p, st.st_size, limit)
    return p


def read_config_text(path: str | os.PathLike, what: str = "file", limit: int = MAX_CONFIG_BYTES) -> str:
    """The text of a configuration file; ConfigError (naming ``what``, the path and the limit) for
    anything but a regular UTF-8 file of at most ``limit`` bytes.  Never blocks on a FIFO."""
    p = check_config_file(path, what, limit)
    try:
        # O_NONBLOCK: should the path have been swapped for a FIFO since the stat, open does not wait for a writer
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r} cannot be read ({exc.strerror})") from None
    try:
        st = os.fstat(fd)
        _refuse_mode(what, p, st.st_mode, limit)
        _refuse_size(what, p, st.st_size, limit)
        chunks, n = [], 0
        while n <= limit:  # the file may grow while it is read
            b = os.read(fd, limit + 1 - n)
            if not b:
                break
            chunks.append(b)
            n += len(b)
        _refuse_size(what, p, n, limit)
    except OSError as exc:
        raise ConfigError(f"{what} {str(p)!r} cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {str(p)!r} is not UTF-8 text (byte {exc.start}); valid: a YAML text file") from None


# the quoted stretches of a YAML error message, in order ("expected ',' or ']', but got '<stream end>'")
_QUOTED = re.compile(r"'[^']*'|\"[^\"]*\"")


def _token(m: re.Match) -> str:
    """A quoted token of the file (alias, tag, ...) as '...'; one or two characters (',', '\t') and
    the names of token kinds ('<block end>') are PyYAML's words, kept."""
    inner = m.group(0)[1:-1]
    return m.group(0) if len(inner) <= 2 or inner.startswith("<") else "'...'"


def yaml_problem(exc: Exception) -> str:
    """What a PyYAML error says, without the excerpt of the file it prints: the problem (quoted
    tokens of the file replaced by '...'), where (line, column, 1-based) and, for a construct left
    open, where it started."""
    import yaml

    if not isinstance(exc, yaml.MarkedYAMLError):
        return type(exc).__name__
    where = exc.problem_mark or exc.context_mark
    started = exc.context_mark if exc.problem_mark is not None and exc.context_mark is not None else None
    context = _QUOTED.sub(_token, exc.context) if exc.context else ""
    if context and started is not None and (started.line, started.column) != (where.line, where.column):
        context += f" (from line {started.line + 1}, column {started.column + 1})"
    problem = _QUOTED.sub(_token, exc.problem) if exc.problem else ""
    text = ", ".join(s for s in (context, problem) if s) or type(exc).__name__
    if where is not None:
        text += f" at line {where.line + 1}, column {where.column + 1}"
    return text


def load_config_yaml(path: str | os.PathLike, what: str = "file", limit: int = MAX_CONFIG_BYTES) -> Any:
    """:func:`read_config_text` parsed by ``yaml.safe_load``; a syntax error is a one-line ConfigError
    that names the path and the line, and quotes nothing of the file."""
    import yaml

    text = read_config_text(path, what, limit)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} {str(path)!r}: not valid YAML: {yaml_problem(exc)}") from None
