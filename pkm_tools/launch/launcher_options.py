"""The ``launcher`` section of a scenario: what ``pkm launch`` and ``launch/pkm.launch.py`` do
with the node processes (respawn, CPU layout), as launch_ros's ``Node(respawn=..., respawn_delay=...)``.

    launcher:                      # no node has this name: rcl reads it and nothing takes it
      ros__parameters:
        respawn: [controller]      # restarted when their process exits: planner, controller
        respawn_delay: 1.0         # s (wall) between the exit and the restart
        cpu_layout: auto           # a realtime recording on 2-3 CPUs: simulator+controller on one CPU; off

The simulator is never respawned: it holds the run (sim time, the robot's state, the
disturbance schedule); a new one would start the run over from its initial state while the
planner and controller carry on from where they were.  When it exits, the set stops.
A respawned controller or planner resumes the run: in lockstep the simulator re-publishes
the state it waits on every ``effort_timeout`` (the new controller answers it), in realtime
it applies zero efforts until efforts come again.  ROS-free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

__all__ = ["CPU_LAYOUTS", "RESPAWNABLE", "SECTION", "LauncherOptions", "respawn_set", "check_delay",
           "check_cpu_layout", "read_launcher_options"]

#: Nodes that may be respawned (module docstring: why not the simulator).
RESPAWNABLE = ("planner", "controller")
#: The scenario's section for the launcher.
SECTION = "launcher"
DEFAULT_RESPAWN_DELAY = 1.0
#: ``cpu_layout`` values (:mod:`.cpu_layout`: what ``auto`` does)
CPU_LAYOUTS = ("auto", "off")


@dataclass
class LauncherOptions:
    respawn: tuple[str, ...] = ()  #: node names restarted when their process exits
    respawn_delay: float = DEFAULT_RESPAWN_DELAY  #: s of wall time before a restart
    cpu_layout: str = "auto"  #: where the processes run when recording (one of CPU_LAYOUTS)


def respawn_set(names: Iterable[str] | None, what: str = "respawn") -> tuple[str, ...]:
    """Validated node names to respawn; ``names`` empty or None -> none; ``["all"]`` -> every respawnable one."""
    from pkm_sim.errors import ConfigError

    out: list[str] = []
    for n in names or ():
        if not isinstance(n, str):
            raise ConfigError(f"{what}: {n!r} is not a node name; valid: {list(RESPAWNABLE)} or 'all'")
        if n == "all":
            out += [x for x in RESPAWNABLE if x not in out]
        elif n == "simulator":
            raise ConfigError(f"{what}: the simulator cannot be respawned (it holds the run: a new one would start "
                              f"it over from t = 0 while planner and controller carry on); valid: {list(RESPAWNABLE)}")
        elif n in RESPAWNABLE:
            if n not in out:
                out.append(n)
        else:
            raise ConfigError(f"{what}: no node {n!r}; valid: {list(RESPAWNABLE)} or 'all'")
    return tuple(out)


def check_delay(value: Any, what: str = "respawn_delay") -> float:
    from pkm_sim.errors import ConfigError

    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
        raise ConfigError(f"{what}: {value!r}: expected a number of seconds >= 0")
    return float(value)


def check_cpu_layout(value: Any, what: str = "cpu_layout") -> str:
    """``auto`` or ``off`` (YAML 1.1 reads a bare ``off`` as false: taken as ``off``)."""
    from pkm_sim.errors import ConfigError

    if value is False:
        value = "off"
    if not isinstance(value, str) or value not in CPU_LAYOUTS:
        raise ConfigError(f"{what}: {value!r}: expected one of {list(CPU_LAYOUTS)}")
    return str(value)


def read_launcher_options(scenario: str | Path) -> LauncherOptions:
    """The ``launcher`` section of a scenario file (defaults if it has none); the file is parsed whole,
    so a YAML syntax error anywhere in it is a one-line ConfigError with its line and column."""
    from pkm_sim.config_files import load_config_yaml
    from pkm_sim.errors import ConfigError

    doc = load_config_yaml(scenario, "scenario") or {}
    sec = doc.get(SECTION) if isinstance(doc, dict) else None
    if sec is None:
        return LauncherOptions()
    params = sec.get("ros__parameters") if isinstance(sec, dict) else None
    if not isinstance(params, dict):
        raise ConfigError(f"{scenario}: section {SECTION!r}: expected 'ros__parameters:' with {', '.join(_KEYS)}")
    unknown = sorted(set(params) - set(_KEYS))
    if unknown:
        raise ConfigError(f"{scenario}: {SECTION}.{unknown[0]}: unknown key; valid: {list(_KEYS)}")
    names = params.get("respawn", [])
    if isinstance(names, str):
        names = [names]
    return LauncherOptions(respawn=respawn_set(names, f"{scenario}: {SECTION}.respawn"),
                           respawn_delay=check_delay(params.get("respawn_delay", DEFAULT_RESPAWN_DELAY),
                                                     f"{scenario}: {SECTION}.respawn_delay"),
                           cpu_layout=check_cpu_layout(params.get("cpu_layout", "auto"),
                                                       f"{scenario}: {SECTION}.cpu_layout"))


_KEYS = ("respawn", "respawn_delay", "cpu_layout")
