"""The ``pkm`` argument parser and its checked argument types: a usage error is one line (exit
status 2) naming the argument, the value and the valid range; negative numbers are values."""
from __future__ import annotations

import argparse
import math
import re
from typing import Any, Callable

__all__ = ["PkmArgumentParser", "yaml_float", "ranged", "checked", "finite"]

#: A number, negative ones included, as YAML writes it: -1, -1e-3, -.5, -.inf, -inf (argparse's own
#: pattern knows only -1 and -.5 and takes every other negative value for an option).
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?|\.?(inf|Inf|INF|nan|NaN|NAN)|infinity)$")


class PkmArgumentParser(argparse.ArgumentParser):
    """argparse with a usage error on one line (exit 2) and negative numbers taken as values."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER
        self.subcommands: dict[str, PkmArgumentParser] = {}  # name -> parser of each sub-command

    def add_subparsers(self, **kwargs: Any) -> Any:
        action = super().add_subparsers(**kwargs)
        self.subcommands = action.choices  # filled by action.add_parser (parsers of this class)
        return action

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def yaml_float(text: str) -> float:
    """A float from Python's or YAML's spelling (``-.inf``, ``.nan`` as well as ``-inf``, ``nan``)."""
    return float(text.replace(".inf", "inf").replace(".Inf", "inf").replace(".nan", "nan").replace(".NaN", "nan"))


def _kind_word(kind: Callable[[str], Any]) -> str:
    return "an integer" if kind is int else "a number"


def ranged(kind: Callable[[str], Any], lo: float | None = None, hi: float | None = None, *,
           open_lo: bool = False, what: str = "") -> Callable[[str], Any]:
    """An argparse type: ``kind`` of the text, finite, in [lo, hi] (lo excluded with ``open_lo``)."""
    def conv(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {_kind_word(kind)}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r}; valid: a finite number{' ' + what if what else ''}")
        if (lo is not None and (v <= lo if open_lo else v < lo)) or (hi is not None and v > hi):
            rng = f"{'(' if open_lo else '['}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
            raise argparse.ArgumentTypeError(f"{text!r}; valid: {_kind_word(kind)} in {rng}{' ' + what if what else ''}")
        return v
    return conv


def checked(kind: Callable[[str], Any], check: Callable[[Any], str | None]) -> Callable[[str], Any]:
    """An argparse type: ``kind`` of the text, then ``check`` (a rule of :mod:`pkm_sim.service_limits`)."""
    def conv(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {_kind_word(kind)}") from None
        why = check(v)
        if why:
            raise argparse.ArgumentTypeError(why)
        return v
    return conv


def finite(text: str) -> float:
    """An argparse type: any finite number."""
    return ranged(yaml_float)(text)
