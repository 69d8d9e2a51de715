"""What a launch is asked for (:class:`LaunchRequest`) and what it will start (:class:`LaunchPlan`):
every argument and the scenario's ``launcher`` section checked, and each node's command-line
parameters worked out, before any process starts."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from .node_set import NODE_MODULES, mode_overrides, scenario_path

__all__ = ["LaunchRequest", "LaunchPlan", "plan_launch"]

#: The depth of every node's queues while recording: a recorder may lag, the writers keep what it has not read.
RECORDING_QOS_DEPTH = 20000


@dataclass
class LaunchRequest:
    """The node set a launch is asked to run (``pkm launch``'s options)."""

    record: str | os.PathLike | None = None  #: bag folder to record every topic into (a new one)
    until: float | None = None  #: s of sim time to stop at (> 0); replaces the scenario's end_time
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)  #: {node: {parameter: value}} after the files
    domain_id: int | None = None  #: ROS_DOMAIN_ID of the nodes (None: inherited)
    log_dir: str | os.PathLike | None = None  #: one log per node there instead of the terminal
    echo: bool = True  #: without log_dir: the nodes' output on the terminal (False: discarded)
    namespace: str | None = None  #: ROS namespace of the node set (the package docstring)
    #: nodes restarted when their process exits (planner, controller; "all"); None: the scenario's launcher section
    respawn: Sequence[str] | None = None
    respawn_delay: float | None = None  #: wall s before a restart (None: the scenario's, else 1)
    cpu_layout: str | None = None  #: auto or off (:mod:`.cpu_layout`; None: the scenario's, else auto)
    planner: bool = True  #: start the planner (False: the controller follows pkm/joint_trajectory)
    start_paused: bool = False  #: the simulation waits paused for a play (pkm sim play)


@dataclass
class LaunchPlan:
    """What a launch starts, every part checked."""

    scenario: Path
    namespace: str  #: "" = the root
    nodes: tuple[str, ...]  #: the nodes started, in order
    parameters: dict[str, dict[str, Any]]  #: {node: {parameter: value}} given on its command line
    record: str | os.PathLike | None  #: the bag folder (a new one), as given
    until: float | None
    start_paused: bool
    respawn: tuple[str, ...]  #: nodes restarted when their process exits
    respawn_delay: float  #: wall s
    realtime: bool  #: the simulator runs in realtime mode
    placement: dict[str, frozenset[int]] | None  #: {process: CPUs} (:func:`.cpu_layout.layout`); None: the OS's
    env: dict[str, str]  #: the nodes' environment
    domain_id: int | None
    log_dir: Path | None
    echo: bool


def runs_in_realtime(scenario: Path, simulator_parameters: dict[str, Any]) -> bool:
    """Whether the simulator of ``scenario`` (with its command-line parameters) runs in realtime mode."""
    from pkm_sim.params import load_node_parameters

    mode = simulator_parameters.get("mode")
    if mode is None:
        try:
            mode = load_node_parameters(scenario, "/simulator").get("mode")
        except Exception:  # noqa: BLE001 - the simulator itself reports a bad file
            mode = None
    return mode == "realtime"


def plan_launch(scenario: str | os.PathLike | None, request: LaunchRequest) -> LaunchPlan:
    """The plan of ``request`` for ``scenario``; a bad argument, scenario or launcher section is a
    one-line ConfigError here, before any process starts."""
    from pkm_ros.names import normalize_namespace

    from . import cpu_layout
    from ..bag import check_new_bag
    from .launcher_options import check_cpu_layout, check_delay, read_launcher_options, respawn_set
    from .overrides import check_until, checked_overrides

    ns = normalize_namespace(request.namespace)
    record = request.record
    if record is not None:
        check_new_bag(record, "--record")  # the bag is written only at the end: refused now, not then
    scen = scenario_path(scenario)
    until = check_until(request.until)
    overrides = checked_overrides(request.overrides or {}, tuple(NODE_MODULES))
    opts = read_launcher_options(scen)
    respawn = opts.respawn if request.respawn is None else respawn_set(request.respawn, "--respawn")
    delay = opts.respawn_delay if request.respawn_delay is None else check_delay(request.respawn_delay,
                                                                                 "--respawn-delay")
    env = dict(os.environ)
    if request.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(request.domain_id))
    nodes = tuple(n for n in NODE_MODULES if request.planner or n != "planner")
    # a recording starts paused: the launch plays it once the recorder hears every publisher
    modes = mode_overrides(request.planner, request.start_paused or record is not None)
    parameters = {n: {**modes[n], **overrides.get(n, {})} for n in NODE_MODULES}
    if until is not None:
        parameters["simulator"]["end_time"] = float(until)
    if record is not None:
        for n in NODE_MODULES:
            parameters[n].setdefault("qos_depth", RECORDING_QOS_DEPTH)
    realtime = runs_in_realtime(scen, parameters["simulator"])
    layout_mode = opts.cpu_layout if request.cpu_layout is None else check_cpu_layout(request.cpu_layout, "--cpu-layout")
    return LaunchPlan(
        scenario=scen, namespace=ns, nodes=nodes, parameters=parameters, record=record, until=until,
        start_paused=request.start_paused, respawn=tuple(n for n in respawn if n in nodes), respawn_delay=delay,
        realtime=realtime, placement=cpu_layout.layout(layout_mode, recording=record is not None, realtime=realtime),
        env=env, domain_id=None if request.domain_id is None else int(request.domain_id),
        log_dir=None if request.log_dir is None else Path(request.log_dir), echo=request.echo)
