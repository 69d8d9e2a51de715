"""The node set a launch starts: its nodes and their modules, which run on the simulator's clock,
the parameters of ``--no-planner`` and ``--start-paused``, the scenario resolver and each node's
command line; shared by ``pkm launch`` and launch/pkm.launch.py."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Sequence

__all__ = ["NODE_MODULES", "SIM_TIME_NODES", "mode_overrides", "config_dir", "scenarios_dir", "scenario_path",
           "node_command"]

#: Node name -> module with ``main`` (the console scripts pkm-simulator etc. run the same).
NODE_MODULES = {
    "simulator": "pkm_sim.ros.node",
    "planner": "pkm_planner.ros.node",
    "controller": "pkm_control.ros.node",
}


#: The nodes that run on the simulator's /clock (use_sim_time: true), here and in launch/pkm.launch.py.
#: The simulator itself keeps the wall clock: it is the source of /clock.
SIM_TIME_NODES = ("planner", "controller")


def mode_overrides(planner: bool = True, start_paused: bool = False) -> dict[str, dict[str, Any]]:
    """{node: {parameter: value}} of ``--no-planner`` (``planner:=false``: the controller follows
    pkm/joint_trajectory, the simulator starts without a planner) and ``--start-paused``
    (``start_paused:=true``), for ``pkm launch`` and launch/pkm.launch.py alike."""
    out: dict[str, dict[str, Any]] = {n: {} for n in NODE_MODULES}
    if not planner:
        out["simulator"]["wait_for_planner"] = False
        out["controller"]["setpoint_source"] = "trajectory"
    if start_paused:
        out["simulator"]["start_paused"] = True
    return out


def config_dir() -> Path:
    from pkm_sim.robot import robots_dir

    return robots_dir().parent


def scenarios_dir() -> Path:
    return config_dir() / "scenarios"


def scenario_path(scenario: str | os.PathLike | None) -> Path:
    """A scenario file: a path (absolute, or relative to the working folder), or a name in
    config/scenarios with or without ``.yaml`` (default ``paper_3prrr``).  The one resolver
    of ``pkm launch`` and of launch/pkm.launch.py's ``scenario`` argument."""
    from pkm_sim.config_files import check_config_file
    from pkm_sim.errors import ConfigError

    if scenario is None:
        scenario = "paper_3prrr"
    p = Path(scenario)
    if p.exists():  # the nodes' rcl reads it: a FIFO, folder or huge file is refused here
        return check_config_file(p, "scenario").resolve()
    q = scenarios_dir() / (p.name if p.suffix in (".yaml", ".yml") else f"{p.name}.yaml")
    if q.exists():
        return check_config_file(q, "scenario")
    names = sorted(f.stem for f in scenarios_dir().glob("*.yaml"))
    raise ConfigError(f"scenario {str(scenario)!r}: no such file; bundled scenarios: {names}")


def _ros_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_ros_value(x) for x in v) + "]"
    return str(v)


def node_command(node: str, scenario: Path | None, overrides: dict[str, Any] | None = None,
                 extra_params_files: Sequence[Path] = (), namespace: str | None = None) -> list[str]:
    """The command line of one node process (in ``namespace``, with its remaps, if given)."""
    from pkm_ros.names import namespace_remaps, normalize_namespace

    cmd = [sys.executable, "-m", NODE_MODULES[node], "--ros-args", "-r", f"__node:={node}"]
    ns = normalize_namespace(namespace)
    if ns:
        cmd += ["-r", f"__ns:={ns}"]
        for src, dst in namespace_remaps(ns):
            cmd += ["-r", f"{src}:={dst}"]
    base = config_dir() / f"{node}.yaml"
    if base.exists():
        cmd += ["--params-file", str(base)]
    if scenario is not None:
        cmd += ["--params-file", str(scenario)]
    for f in extra_params_files:
        cmd += ["--params-file", str(f)]
    params = {"use_sim_time": True} if node in SIM_TIME_NODES else {}
    params.update(overrides or {})
    for k, v in params.items():
        cmd += ["-p", f"{k}:={_ros_value(v)}"]
    return cmd
