"""``pkm launch``: the three nodes as processes with a scenario's parameters (a stand-in for
``ros2 launch redundant_pkm pkm.launch.py`` where the launch package is not installed).

Each node runs as ``python -m <module> --ros-args -r __node:=<name> --params-file
config/<name>.yaml --params-file SCENARIO [-p ...]`` in its own process group.  With
``record`` the simulator starts paused, the recorder waits until it is matched with
every publisher, then starts the simulation, so the bag holds every message from the
first one.  With ``until`` (s of sim time, > 0; it replaces the scenario's ``end_time``, earlier
or later) the simulator stops there and everything is shut down cleanly once the last
messages are in; Ctrl-C, SIGTERM and SIGHUP do the same at any time (the simulator is
paused first, so the bag holds every message up to its last step).  The nodes also stop if
the launcher is killed (:mod:`pkm_ros.parent_death`), and planner and controller may be
respawned (:mod:`pkm_sim.launch_options`).  Without the planner (``planner=False``, ``pkm launch
--no-planner``) the controller follows ``pkm/joint_trajectory`` (``setpoint_source: trajectory``)
and the simulator starts without waiting for a planner; ``start_paused`` leaves the simulation
paused (recording too) until ``pkm/set_simulation_state`` plays it.

With ``namespace`` (``pkm launch --namespace r1``) each node also gets ``-r __ns:=/r1`` and
the remaps of :func:`pkm_ros.names.namespace_remaps` (``/clock``, ``/tf``, ``/tf_static``,
``/diagnostics`` -> ``/r1/...``), so several node sets share one domain without crosstalk;
the recorder and the simulation-control calls of the launch follow the same names.
"""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

__all__ = ["NODE_MODULES", "SIM_TIME_NODES", "scenario_path", "node_command", "launch", "LaunchResult", "scenarios_dir",
           "config_dir", "mode_overrides", "NodeSetRunningError"]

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


class NodeSetRunningError(ValueError):
    """A live node of the names of the set to launch is on the domain (the message says how to run beside it)."""


@dataclass
class LaunchResult:
    """What a launch did: exit codes, sim time and steps reached, wall time, bag, counts."""

    returncodes: dict[str, int | None] = field(default_factory=dict)
    sim_time: float = 0.0
    steps: int = 0
    wall_time: float = 0.0
    finished: bool = False  #: the simulator stopped: reached end_time (or --until), or failed
    failed: bool = False  #: the run failed: the simulation stopped on an error, or a node exited (see message)
    interrupted: bool = False
    bag: str | None = None
    counts: dict[str, int] = field(default_factory=dict)
    message: str = ""
    processes: dict[str, int] = field(default_factory=dict)  #: pids
    sim_status: str = ""  #: the simulator's latest status text (pkm/get_simulation_state)
    respawns: dict[str, int] = field(default_factory=dict)  #: restarts per node (respawn)
    foreign: str = ""  #: what the recorder left out (publishers outside the node set), "" if nothing


#: Signals on which ``launch`` stops its node set cleanly (SIGINT: Ctrl-C; SIGTERM: kill; SIGHUP: terminal closed).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def stop_process_group(p: subprocess.Popen, steps: Sequence[tuple[int, float]]) -> int | None:
    """Signal the process group of ``p`` with each (signal, s to wait) of ``steps`` in turn
    until it has exited; its return code (None if it outlived every step)."""
    for sig, wait in steps:
        if p.poll() is not None:
            break
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            break
        try:
            p.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    return p.poll()


class _Spawner:
    """Starts processes from one thread that lives until :meth:`close`.

    A node arms its parent-death signal (:mod:`pkm_ros.parent_death`) against the thread that
    forked it: started from a short-lived thread (the launch's supervisor, a test's thread) it
    would be stopped when that thread ends, not when the launcher does.
    """

    def __init__(self) -> None:
        self._jobs: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="pkm-launch-spawner", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            args, kwargs, box, done = job
            try:
                box.append(subprocess.Popen(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                box.append(exc)
            done.set()

    def popen(self, *args: Any, **kwargs: Any) -> subprocess.Popen:
        box: list[Any] = []
        done = threading.Event()
        self._jobs.put((args, kwargs, box, done))
        done.wait()
        if isinstance(box[0], BaseException):
            raise box[0]
        return box[0]

    def close(self) -> None:
        self._jobs.put(None)


class NodeProcesses:
    """The node processes of a launch; each in its own process group (clean shutdown), each
    stopped by the kernel if the launcher dies (:mod:`pkm_ros.parent_death`)."""

    def __init__(self, env: dict[str, str], log_dir: Path | None = None, echo: bool = True) -> None:
        from pkm_ros.live_nodes import NAMES_CHECKED_ENV
        from pkm_ros.parent_death import ENV_VAR

        self.env = dict(env)
        self.env[ENV_VAR] = str(os.getpid())
        self.env[NAMES_CHECKED_ENV] = "1"  # launch() checked the names before it started any
        self.log_dir = log_dir
        self.echo = echo
        self.procs: dict[str, subprocess.Popen] = {}
        self.commands: dict[str, list[str]] = {}
        self._logs: list[Any] = []
        self._spawner = _Spawner()
        #: {node name: CPUs} each started process is pinned to (pkm_tools.cpu_layout); {} = the OS places them
        self.cpus: dict[str, frozenset[int]] = {}

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "ab")
            self._logs.append(out)
            stdout, stderr = out, subprocess.STDOUT
        elif self.echo:
            stdout, stderr = None, None
        else:
            stdout, stderr = subprocess.DEVNULL, subprocess.DEVNULL
        p = self._spawner.popen(cmd, env=self.env, stdout=stdout, stderr=stderr, start_new_session=True)
        if name in self.cpus:  # at once: the interpreter has not started a thread yet, later ones inherit it
            from .cpu_layout import pin

            pin(p.pid, self.cpus[name])
        self.procs[name] = p
        self.commands[name] = list(cmd)
        return p

    @property
    def spawner_thread_id(self) -> int | None:
        """Native id of the thread that forks the nodes (they inherit its nice value)."""
        return self._spawner._thread.native_id

    def alive(self) -> dict[str, bool]:
        return {n: p.poll() is None for n, p in self.procs.items()}

    def stop(self, name: str, timeout: float = 5.0, interrupted: bool = False) -> int | None:
        """SIGINT once (the nodes shut down cleanly), then SIGTERM, then SIGKILL.

        ``interrupted``: SIGINT was sent already (a second one could hit the node's clean-up).
        """
        p = self.procs.get(name)
        if p is None:
            return None
        steps = ((signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0))
        if not interrupted:
            steps = ((signal.SIGINT, timeout),) + steps
        else:
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        return stop_process_group(p, steps)

    def stop_all(self, timeout: float = 5.0) -> dict[str, int | None]:
        sent = set()
        for n, p in self.procs.items():  # signal every node first, then wait for each
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                    sent.add(n)
                except ProcessLookupError:
                    pass
        codes = {n: self.stop(n, timeout, interrupted=n in sent) for n in list(self.procs)}
        for f in self._logs:
            f.close()
        self._logs = []
        self._spawner.close()
        return codes


def _realtime(scenario: Path, simulator_overrides: dict[str, Any]) -> bool:
    """Whether the simulator of ``scenario`` (with its command-line overrides) runs in realtime mode."""
    from pkm_sim.params import load_node_parameters

    mode = simulator_overrides.get("mode")
    if mode is None:
        try:
            mode = load_node_parameters(scenario, "/simulator").get("mode")
        except Exception:  # noqa: BLE001 - the simulator itself reports a bad file
            mode = None
    return mode == "realtime"


def launch(
    scenario: str | os.PathLike | None = None,
    *,
    record: str | os.PathLike | None = None,
    until: float | None = None,
    overrides: dict[str, dict[str, Any]] | None = None,
    domain_id: int | None = None,
    log_dir: str | os.PathLike | None = None,
    echo: bool = True,
    progress: Callable[[str], None] | None = None,
    stop_event: threading.Event | None = None,
    exit_when_finished: bool = True,
    timeout: float | None = None,
    on_started: Callable[[NodeProcesses], None] | None = None,
    status: LaunchResult | None = None,
    supervise_processes: bool = True,
    namespace: str | None = None,
    respawn: Sequence[str] | None = None,
    respawn_delay: float | None = None,
    cpu_layout: str | None = None,
    planner: bool = True,
    start_paused: bool = False,
) -> LaunchResult:
    """Run the node set of ``scenario`` as three processes (see the module docstring).

    ``overrides``: {node: {parameter: value}} set on the command line (after the files);
    ``domain_id``: ROS_DOMAIN_ID for the nodes (default: inherited); ``log_dir``: one log per
    node instead of the terminal; ``stop_event``: set it to stop (like Ctrl-C);
    ``timeout``: wall seconds after which the run is stopped (``interrupted``);
    ``on_started(processes)``: called once the nodes are started (tests use it to kill and
    restart one); ``status``: a LaunchResult updated while running (sim time, steps);
    ``supervise_processes``: stop everything when a node process exits (default);
    ``namespace``: run the node set in this ROS namespace (module docstring);
    ``respawn``: nodes restarted (after ``respawn_delay`` s) when their process exits, as
    launch_ros's ``Node(respawn=True)`` (planner, controller; :mod:`pkm_sim.launch_options`);
    None: the scenario's ``launcher`` section, which also gives the default delay;
    ``cpu_layout``: ``auto`` or ``off`` (:mod:`pkm_tools.cpu_layout`; None: the scenario's, else auto);
    ``planner``: start the planner (False: the controller follows pkm/joint_trajectory instead);
    ``start_paused``: the simulation waits paused for a play (pkm sim play).
    Returns when the simulation finished (``exit_when_finished``), on Ctrl-C/``stop_event``,
    when a node process exits on its own, or at ``timeout``.
    """
    import rclpy

    from pkm_msgs.srv import GetSimulationState, SetSimulationState
    from pkm_ros.live_nodes import already_running, live_nodes
    from pkm_ros.names import node_fqn, normalize_namespace, resolve_name, resolve_topic
    from pkm_ros.interfaces import INPUT_TOPICS, PLANNER_TOPICS, SERVICES, TOPICS
    from pkm_ros.wait_set_loop import spin_node
    from pkm_ros.wait_set_node import WaitSetNode
    from pkm_ros.service_call import first_answer

    from pkm_sim.launch_options import check_cpu_layout, check_delay, read_launcher_options, respawn_set

    from . import cpu_layout as cpu

    from .bag import (REALTIME_RECORDER_NICE, Recorder, check_new_bag, default_topics, lower_thread_priorities,
                      restore_thread_priorities)
    from .overrides import check_until, checked_overrides

    ns = normalize_namespace(namespace)  # a bad name fails here, before any process starts
    if record is not None:
        check_new_bag(record, "--record")  # the bag is written only at the end: refused now, not then
    scen = scenario_path(scenario)
    until = check_until(until)  # and a bad --until or --set (ConfigError)
    overrides = checked_overrides(overrides or {}, tuple(NODE_MODULES))
    opts = read_launcher_options(scen)  # a bad section fails here, before any process starts
    respawning = opts.respawn if respawn is None else respawn_set(respawn, "--respawn")
    respawning = tuple(n for n in respawning if planner or n != "planner")
    delay = opts.respawn_delay if respawn_delay is None else check_delay(respawn_delay, "--respawn-delay")
    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    nodes = [n for n in NODE_MODULES if planner or n != "planner"]
    modes = mode_overrides(planner, start_paused or record is not None)  # a recording plays once it hears every topic
    ov = {n: {**modes[n], **(overrides or {}).get(n, {})} for n in NODE_MODULES}
    if until is not None:
        ov["simulator"]["end_time"] = float(until)
    if record is not None:
        for n in NODE_MODULES:  # a recorder may lag: let the writers keep what it has not read
            ov[n].setdefault("qos_depth", 20000)
    say = progress or (lambda m: print(m, file=sys.stderr, flush=True))
    result = status if status is not None else LaunchResult()
    result.bag = None if record is None else str(record)
    realtime = _realtime(scen, ov["simulator"])
    placement = cpu.layout(opts.cpu_layout if cpu_layout is None else check_cpu_layout(cpu_layout, "--cpu-layout"),
                           recording=record is not None, realtime=realtime)
    t_start = time.monotonic()

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=None if domain_id is None else int(domain_id),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:  # a live node of the set's names on the domain: refused before anything starts (the nodes skip it then)
        running = live_nodes(ctx, [node_fqn(n, ns) for n in nodes], probe="pkm_launch_check")  # only those it starts
        if running:
            raise NodeSetRunningError(already_running(running, ctx.get_domain_id()))
    except BaseException:
        rclpy.try_shutdown(context=ctx)
        raise
    procs = NodeProcesses(env, None if log_dir is None else Path(log_dir), echo=echo)
    if placement is not None:
        procs.cpus = {n: placement[n] for n in nodes}
    node = WaitSetNode("pkm_launch", fast_path=True, context=ctx, start_parameter_services=False, namespace=ns or None)
    topics = default_topics(namespace=ns) if record is not None else {}  # not recording: no per-period reader
    inputs = {resolve_topic(TOPICS[k], ns) for k in INPUT_TOPICS + (() if planner else PLANNER_TOPICS)}
    recorder = Recorder(record, topics, own_nodes=[node_fqn(n, ns) for n in nodes], open_topics=inputs)
    recorder.attach(node)
    niced: dict[int, tuple[int, int, int]] = {}
    if record is not None:  # SCHED_BATCH: a waking recorder does not preempt a loop; beside a realtime one, nice +10 too
        niced = lower_thread_priorities(REALTIME_RECORDER_NICE if realtime else 0, keep=[procs.spawner_thread_id],
                                        batch=True)
    get_cli = node.create_client(GetSimulationState, resolve_name(SERVICES["get_simulation_state"], ns))
    set_cli = node.create_client(SetSimulationState, resolve_name(SERVICES["set_simulation_state"], ns))
    stop = stop_event or threading.Event()
    done = threading.Event()
    prev_handlers = {}
    if threading.current_thread() is threading.main_thread():  # Ctrl-C, kill, a closed terminal: a clean stop
        for sig in STOP_SIGNALS:
            prev_handlers[sig] = signal.signal(sig, lambda *_: (setattr(result, "interrupted", True), stop.set()))

    def call(cli: Any, req: Any, wait: float = 2.0, tries: int = 1) -> Any:
        """The answer to ``req`` (None without one); ``tries`` > 1 for a request that may arrive twice:
        sent again every ``wait`` s, ``tries`` times at most (pkm_ros.service_call)."""
        if not cli.wait_for_service(timeout_sec=wait):
            return None
        return first_answer(cli, req, wait * tries, wait if tries > 1 else None, lambda: time.sleep(0.005),
                            stop=done.is_set)  # the node is spun by the main thread

    def supervise() -> None:
        try:
            for name in nodes:
                procs.start(name, node_command(name, scen, ov[name], namespace=ns))
                result.processes[name] = procs.procs[name].pid
            if on_started:
                on_started(procs)
            say(f"pkm launch: {scen.name}: {', '.join(nodes)} started" + (f" in {ns}" if ns else "")
                + (f", recording to {record}" if record else "") + (f", until t = {until:g} s" if until else "")
                + (", paused (pkm sim play starts it)" if start_paused else "")
                + (f"; {cpu.describe(placement)}" if placement else "")
                + (f", respawning {', '.join(respawning)} after {delay:g} s" if respawning else ""))
            if record is not None:  # start only once the recorder hears every publisher
                t0 = time.monotonic()
                while not stop.is_set():
                    m = {t: v for t, v in recorder.matched().items() if t not in inputs}
                    if all(v >= 1 for v in m.values()):  # every publisher exists from its node's start
                        break
                    if time.monotonic() - t0 > 60.0:
                        raise RuntimeError(f"recorder: publishers not found within 60 s: {m}")
                    if not all(procs.alive().values()):
                        return
                    time.sleep(0.05)
                recorder.prepare()  # the bag's connections, before the traffic (not at first messages, mid-run)
                time.sleep(0.3)  # let the node pairs match among themselves
                if start_paused:  # what is sent from now on is in the bag (a goal before play included)
                    say("pkm launch: recording: every publisher matched; paused until pkm sim play")
                req = SetSimulationState.Request(state=SetSimulationState.Request.STATE_PLAYING)
                r = None
                while r is None and not stop.is_set() and not start_paused:
                    r = call(set_cli, req)
                    if not all(procs.alive().values()):
                        return
            last_report = time.monotonic()
            last_k = 0
            while not stop.is_set():
                if timeout is not None and time.monotonic() - t_start > timeout:
                    result.interrupted = True
                    result.message = f"timeout after {timeout:g} s"
                    return
                if supervise_processes and not all(procs.alive().values()):
                    dead = [n for n, a in procs.alive().items() if not a]
                    if any(n not in respawning for n in dead):
                        codes = ", ".join(f"{n} (exit code {procs.procs[n].poll()})" for n in dead if n not in respawning)
                        result.failed = True
                        result.message = f"node process(es) exited: {codes}; its output above says why"
                        return
                    respawn_dead(dead)
                st = call(get_cli, GetSimulationState.Request(), wait=1.0)
                if st is not None:
                    result.sim_time = st.sim_time.sec + st.sim_time.nanosec * 1e-9
                    result.steps = int(st.step)
                    result.sim_status = st.message
                    if st.state == GetSimulationState.Response.STATE_FINISHED:
                        result.finished = True
                        result.message = st.message
                        if st.failure:  # stopped on an error, not at end_time
                            result.failed = True
                            result.message = f"simulator failed: {st.failure}"
                        if exit_when_finished:
                            _drain(recorder, result.steps)
                            return
                now = time.monotonic()
                if now - last_report > 2.0:
                    rate = (result.steps - last_k) / (now - last_report)
                    say(f"pkm launch: t = {result.sim_time:.4f} s, {result.steps} steps, {rate:.0f} steps per wall s")
                    last_report, last_k = now, result.steps
                time.sleep(0.1)
        except Exception as exc:  # noqa: BLE001 - report and shut down cleanly
            result.message = f"launch failed: {type(exc).__name__}: {exc}"
        finally:
            try:
                wind_down()
            finally:
                done.set()

    exited_at: dict[str, float] = {}

    def respawn_dead(dead: list[str]) -> None:
        """Restart each of ``dead`` (all respawnable) ``delay`` s after its exit was seen."""
        now = time.monotonic()
        for n in dead:
            if n not in exited_at:
                exited_at[n] = now
                say(f"pkm launch: {n} exited with code {procs.procs[n].returncode}; "
                    f"respawning in {delay:g} s")
            elif now - exited_at[n] >= delay:
                procs.start(n, procs.commands[n])
                result.processes[n] = procs.procs[n].pid
                result.respawns[n] = result.respawns.get(n, 0) + 1
                del exited_at[n]
                say(f"pkm launch: {n} respawned (pid {procs.procs[n].pid})")

    def wind_down() -> None:
        """Stopped before the end (Ctrl-C, kill, timeout, a node gone): pause the simulator so that
        nothing more is published, let the recorder take every message up to its last step, and
        report that step (the simulator's own count, asked once the traffic has stopped)."""
        if result.finished or not procs.alive().get("simulator", False):
            return
        paused = call(set_cli, SetSimulationState.Request(state=SetSimulationState.Request.STATE_PAUSED), tries=3)
        if paused is None or not paused.success:
            return
        for _ in range(2):  # again after the drain: a step that was under way when the pause came
            st = call(get_cli, GetSimulationState.Request(), tries=3)
            if st is None:
                return
            result.sim_time = st.sim_time.sec + st.sim_time.nanosec * 1e-9
            result.steps = int(st.step)
            result.sim_status = st.message
            if record is None:
                return
            t_ns = st.sim_time.sec * 1_000_000_000 + st.sim_time.nanosec
            _wait_quiet(lambda t_ns=t_ns: recorder.clock_ns >= t_ns)  # its last /clock in, and nothing more coming

    def _wait_quiet(ready: Callable[[], bool], quiet: float = 1.0, stall: float = 15.0, limit: float = 60.0) -> None:
        """Until ``ready()`` and no state for ``quiet`` s (or ``stall`` s without any progress, or
        ``limit`` s in all: a paused realtime simulator may still publish now and then)."""
        from pkm_ros.interfaces import TOPICS

        per_step = [resolve_topic(TOPICS[k], ns) for k in ("clock", "joint_states")]
        last_total, since, t0 = -1, time.monotonic(), time.monotonic()
        while time.monotonic() - since < stall and time.monotonic() - t0 < limit:
            total = sum(recorder.counts.get(t, 0) for t in per_step)
            if total != last_total:
                last_total, since = total, time.monotonic()
            if ready() and time.monotonic() - since > quiet:
                return
            time.sleep(0.05)

    def _take_the_rest(quiet: float = 0.5, limit: float = 5.0) -> None:
        """After the nodes stopped: take what is still queued for the recorder (their last words)."""
        t0 = time.monotonic()
        last = [sum(recorder.counts.values()), time.monotonic()]

        def settled() -> bool:
            now, total = time.monotonic(), sum(recorder.counts.values())
            if total != last[0]:
                last[:] = [total, now]
            return now - last[1] > quiet or now - t0 > limit
        spin_node(node, until=settled)

    def _drain(rec: Recorder, steps: int) -> None:
        """Wait until the recorder has every per-period message of the last step and traffic has stopped.

        The recorder may lag far behind the loop on a loaded machine: the wait is bounded by
        a lack of progress (15 s without a new message), not by a total time.
        """
        from pkm_ros.interfaces import TOPICS

        if record is None:  # nothing subscribed, nothing to wait for
            return
        per_period = {resolve_topic(TOPICS["clock"], ns): steps + 1, resolve_topic(TOPICS["joint_states"], ns): steps + 1,
                      resolve_topic(TOPICS["efforts"], ns): steps}
        last_total, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 15.0:
            total = sum(rec.counts.values())
            if total != last_total:
                last_total, quiet_since = total, time.monotonic()
            complete = all(rec.counts.get(t, 0) >= n for t, n in per_period.items())
            if complete and time.monotonic() - quiet_since > 1.0:
                return
            time.sleep(0.05)

    # the recorder, the DDS threads, the spawner (a node starts on its CPUs: NodeProcesses.start);
    # undone below (an in-process caller, a test, keeps its CPUs)
    pinned = cpu.pin_self(placement["launcher"]) if placement is not None else {}
    sup = threading.Thread(target=supervise, name="pkm-launch", daemon=True)
    sup.start()
    try:
        spin_node(node, until=done.is_set)  # the supervisor ends it, after winding down on a stop
    finally:
        done.set()
        sup.join(timeout=15.0)
        result.returncodes = procs.stop_all()
        if record is not None:
            try:
                _take_the_rest()
            except Exception:  # noqa: BLE001 - the bag is closed below whatever happens
                pass
        recorder.close()
        result.foreign = recorder.left_out()
        restore_thread_priorities(niced)
        cpu.unpin(pinned)
        result.counts = dict(recorder.counts)
        if record is not None and Path(record, "metadata.yaml").exists():
            from .bag import topic_counts

            result.counts = topic_counts(record)  # what the bag holds, read back
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for sig, handler in prev_handlers.items():
            signal.signal(sig, handler)
        result.wall_time = time.monotonic() - t_start
    if stop.is_set() and not result.finished:
        result.interrupted = True
    return result
