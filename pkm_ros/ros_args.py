"""What a node's command line says in its ``--ros-args`` sections, read before rcl reads it."""
from __future__ import annotations

import os
from typing import Sequence

__all__ = ["ros_argument_values", "command_line_parameters", "params_file_error"]


def ros_argument_values(args: Sequence[str], flags: tuple[str, ...]) -> list[str]:
    """The values following any of ``flags`` in the ``--ros-args`` sections of ``args``."""
    out, ros, it = [], False, iter(args)
    for a in it:
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a in flags:
            out.append(next(it, ""))
    return out


def command_line_parameters(args: Sequence[str]) -> list[str]:
    """The names given with ``-p NAME:=VALUE`` / ``--param NAME:=VALUE`` in ``--ros-args`` sections."""
    return [item.partition(":=")[0] for item in ros_argument_values(args, ("-p", "--param"))]


def params_file_error(argv: Sequence[str]) -> str | None:
    """Why a ``--params-file`` of ``argv`` cannot be read (missing, not a regular file, not YAML), or
    None: checked before rcl reads them, which logs several lines of its own for each of these."""
    from pkm_sim.config_files import load_config_yaml

    for f in ros_argument_values(argv, ("--params-file",)):
        if not os.path.isfile(f):
            return f"--params-file {f!r}: {'not a regular file' if os.path.exists(f) else 'no such file'}"
        try:
            load_config_yaml(f, "--params-file")
        except ValueError as exc:
            return str(exc)
    return None
