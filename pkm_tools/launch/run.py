"""One launch of a planned node set (:class:`LaunchRun`): the node processes, the launcher's node
with the recorder and the simulation-state clients, and a supervisor thread that starts the
nodes, plays a recording once the recorder hears every publisher, follows the simulation,
respawns nodes and winds down; :func:`launch` plans and runs one."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable

from .node_set import node_command
from .plan import LaunchPlan, LaunchRequest, plan_launch
from .processes import STOP_SIGNALS, NodeProcesses
from .recording import LaunchRecorder

__all__ = ["LaunchResult", "Supervision", "NodeSetRunningError", "LaunchRun", "launch"]

#: wall s between the launch's progress lines
PROGRESS_EVERY_S = 2.0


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


def _to_stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@dataclass
class Supervision:
    """How the caller of :func:`launch` follows the run."""

    progress: Callable[[str], None] = _to_stderr  #: where the progress lines go
    stop_event: threading.Event | None = None  #: set it to stop (like Ctrl-C)
    exit_when_finished: bool = True  #: return when the simulation finished (False: only on a stop)
    timeout: float | None = None  #: wall s after which the run is stopped (``interrupted``)
    #: called with the NodeProcesses once the nodes are started (tests kill and restart one)
    on_started: Callable[[NodeProcesses], None] | None = None
    status: LaunchResult | None = None  #: a LaunchResult updated while running (sim time, steps)
    supervise_processes: bool = True  #: stop everything when a node process exits (one not respawned)


class LaunchRun:
    """One run of ``plan`` (the package docstring), followed as ``supervision`` says."""

    def __init__(self, plan: LaunchPlan, supervision: Supervision) -> None:
        self.plan = plan
        self.supervision = supervision
        self.say = supervision.progress or _to_stderr
        self.result = supervision.status if supervision.status is not None else LaunchResult()
        self.result.bag = None if plan.record is None else str(plan.record)
        self.stop = supervision.stop_event or threading.Event()
        self.done = threading.Event()  # set by the supervisor once it has wound down
        self._exited_at: dict[str, float] = {}  # respawnable nodes seen exited, and when

    # ------------------------------------------------------------------ the launcher's process
    def run(self) -> LaunchResult:
        """Start, spin the launcher's node until the supervisor is done, shut everything down."""
        from pkm_ros.wait_set_loop import spin_node

        self.t_start = time.monotonic()
        self.ctx = self._checked_context()
        self._set_up_launcher()
        supervisor = threading.Thread(target=self.supervise, name="pkm-launch", daemon=True)
        supervisor.start()
        try:
            spin_node(self.node, until=self.done.is_set)  # the supervisor ends it, after winding down on a stop
        finally:
            self.done.set()
            supervisor.join(timeout=15.0)
            self._shut_down()
        if self.stop.is_set() and not self.result.finished:
            self.result.interrupted = True
        return self.result

    def _set_up_launcher(self) -> None:
        """The node processes (not started yet), the launcher's node with the recorder and the
        simulation-state clients, the recorder's scheduling and CPUs, the stop signals."""
        from pkm_msgs.srv import GetSimulationState, SetSimulationState
        from pkm_ros.interfaces import SERVICES
        from pkm_ros.wait_set_node import WaitSetNode
        from pkm_ros.names import resolve_name

        from ..bag import REALTIME_RECORDER_NICE, lower_thread_priorities
        from . import cpu_layout

        plan = self.plan
        self.procs = NodeProcesses(plan.env, plan.log_dir, echo=plan.echo)
        if plan.placement is not None:
            self.procs.cpus = {n: plan.placement[n] for n in plan.nodes}
        self.node = WaitSetNode("pkm_launch", fast_path=True, context=self.ctx, start_parameter_services=False,
                            namespace=plan.namespace or None)
        self.launch_recorder = LaunchRecorder(plan, self.node)
        self._niced: dict[int, tuple[int, int, int]] = {}
        if plan.record is not None:  # SCHED_BATCH: a waking recorder does not preempt a loop; beside a realtime one,
            self._niced = lower_thread_priorities(REALTIME_RECORDER_NICE if plan.realtime else 0,  # a higher nice too
                                                  keep=[self.procs.spawner_thread_id], batch=True)
        self.get_state = self.node.create_client(GetSimulationState,
                                                 resolve_name(SERVICES["get_simulation_state"], plan.namespace))
        self.set_state = self.node.create_client(SetSimulationState,
                                                 resolve_name(SERVICES["set_simulation_state"], plan.namespace))
        self._previous_handlers = {}
        if threading.current_thread() is threading.main_thread():  # Ctrl-C, kill, a closed terminal: a clean stop
            for sig in STOP_SIGNALS:
                self._previous_handlers[sig] = signal.signal(sig, self._on_stop_signal)
        # the recorder, the DDS threads, the spawner (a node starts on its CPUs: NodeProcesses.start);
        # undone below (an in-process caller, a test, keeps its CPUs)
        self._pinned = cpu_layout.pin_self(plan.placement["launcher"]) if plan.placement is not None else {}

    def _checked_context(self) -> Any:
        """An rclpy context on the plan's domain, once no live node has a name of the set to start
        (refused before anything starts; the nodes then skip that check)."""
        import rclpy

        from pkm_ros.live_nodes import already_running, live_nodes
        from pkm_ros.names import node_fqn

        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=self.plan.domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        try:
            running = live_nodes(ctx, [node_fqn(n, self.plan.namespace) for n in self.plan.nodes],
                                 probe="pkm_launch_check")
            if running:
                raise NodeSetRunningError(already_running(running, ctx.get_domain_id()))
        except BaseException:
            rclpy.try_shutdown(context=ctx)
            raise
        return ctx

    def _on_stop_signal(self, *_: Any) -> None:
        self.result.interrupted = True
        self.stop.set()

    def _shut_down(self) -> None:
        """Stop the nodes, close the bag (after their last words) and put the launcher back as it was."""
        import rclpy

        from ..bag import restore_thread_priorities, topic_counts
        from . import cpu_layout

        result, plan, recorder = self.result, self.plan, self.launch_recorder.recorder
        result.returncodes = self.procs.stop_all()
        if plan.record is not None:
            try:
                self.launch_recorder.take_the_rest()
            except Exception:  # noqa: BLE001 - the bag is closed below whatever happens
                pass
        recorder.close()
        result.foreign = recorder.left_out()
        restore_thread_priorities(self._niced)
        cpu_layout.unpin(self._pinned)
        result.counts = dict(recorder.counts)
        if plan.record is not None and Path(plan.record, "metadata.yaml").exists():
            result.counts = topic_counts(plan.record)  # what the bag holds, read back
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        for sig, handler in self._previous_handlers.items():
            signal.signal(sig, handler)
        result.wall_time = time.monotonic() - self.t_start

    # ------------------------------------------------------------------ the supervisor thread
    def supervise(self) -> None:
        """Start the nodes, play a recording, follow the run until it ends; then wind down."""
        try:
            self.start_nodes()
            if self.plan.record is not None and not self.start_recording():
                return
            self.follow()
        except Exception as exc:  # noqa: BLE001 - report and shut down cleanly
            self.result.message = f"launch failed: {type(exc).__name__}: {exc}"
        finally:
            try:
                self.wind_down()
            finally:
                self.done.set()

    def _nodes_alive(self) -> bool:
        return all(self.procs.alive().values())

    def call(self, client: Any, request: Any, wait: float = 2.0, tries: int = 1) -> Any:
        """The answer to ``request`` (None without one); ``tries`` > 1 for a request that may arrive
        twice: sent again every ``wait`` s, ``tries`` times at most (pkm_ros.service_call)."""
        from pkm_ros.service_call import first_answer

        if not client.wait_for_service(timeout_sec=wait):
            return None
        return first_answer(client, request, wait * tries, wait if tries > 1 else None, lambda: time.sleep(0.005),
                            stop=self.done.is_set)  # the node is spun by the main thread

    def start_nodes(self) -> None:
        plan = self.plan
        for name in plan.nodes:
            self.procs.start(name, node_command(name, plan.scenario, plan.parameters[name], namespace=plan.namespace))
            self.result.processes[name] = self.procs.procs[name].pid
        if self.supervision.on_started:
            self.supervision.on_started(self.procs)
        self.say(self._start_line())

    def _start_line(self) -> str:
        from . import cpu_layout

        plan = self.plan
        return (f"pkm launch: {plan.scenario.name}: {', '.join(plan.nodes)} started"
                + (f" in {plan.namespace}" if plan.namespace else "")
                + (f", recording to {plan.record}" if plan.record else "")
                + (f", until t = {plan.until:g} s" if plan.until else "")
                + (", paused (pkm sim play starts it)" if plan.start_paused else "")
                + (f"; {cpu_layout.describe(plan.placement)}" if plan.placement else "")
                + (f", respawning {', '.join(plan.respawn)} after {plan.respawn_delay:g} s" if plan.respawn else ""))

    def start_recording(self) -> bool:
        """Once the recorder hears every publisher, play the simulation (unless asked to start
        paused: what is sent from then on is in the bag); False if a node exited meanwhile."""
        from pkm_msgs.srv import SetSimulationState

        if not self.launch_recorder.wait_for_publishers(self.stop, self._nodes_alive):
            return False
        time.sleep(0.3)  # let the node pairs match among themselves
        if self.plan.start_paused:
            self.say("pkm launch: recording: every publisher matched; paused until pkm sim play")
            return True
        req = SetSimulationState.Request(state=SetSimulationState.Request.STATE_PLAYING)
        answer = None
        while answer is None and not self.stop.is_set():
            answer = self.call(self.set_state, req)
            if not self._nodes_alive():
                return False
        return True

    def follow(self) -> None:
        """Until a stop, the timeout, a node's exit or (``exit_when_finished``) the end of the simulation:
        the simulator's state into the result, the respawns, a progress line every few seconds."""
        sup, result = self.supervision, self.result
        last_report, last_steps = time.monotonic(), 0
        while not self.stop.is_set():
            if sup.timeout is not None and time.monotonic() - self.t_start > sup.timeout:
                result.interrupted = True
                result.message = f"timeout after {sup.timeout:g} s"
                return
            if sup.supervise_processes and not self._nodes_alive() and not self.respawn_or_fail():
                return
            if self.poll_state() and sup.exit_when_finished:
                self.launch_recorder.drain(result.steps)
                return
            now = time.monotonic()
            if now - last_report > PROGRESS_EVERY_S:
                rate = (result.steps - last_steps) / (now - last_report)
                self.say(f"pkm launch: t = {result.sim_time:.4f} s, {result.steps} steps, {rate:.0f} steps per wall s")
                last_report, last_steps = now, result.steps
            time.sleep(0.1)

    def respawn_or_fail(self) -> bool:
        """Some node exited: False (the run failed) unless each is respawnable; those are restarted
        ``respawn_delay`` s after their exit was seen."""
        dead = [n for n, alive in self.procs.alive().items() if not alive]
        lost = [n for n in dead if n not in self.plan.respawn]
        if lost:
            codes = ", ".join(f"{n} (exit code {self.procs.procs[n].poll()})" for n in lost)
            self.result.failed = True
            self.result.message = f"node process(es) exited: {codes}; its output above says why"
            return False
        now = time.monotonic()
        for n in dead:
            if n not in self._exited_at:
                self._exited_at[n] = now
                self.say(f"pkm launch: {n} exited with code {self.procs.procs[n].returncode}; "
                         f"respawning in {self.plan.respawn_delay:g} s")
            elif now - self._exited_at[n] >= self.plan.respawn_delay:
                self.procs.start(n, self.procs.commands[n])
                self.result.processes[n] = self.procs.procs[n].pid
                self.result.respawns[n] = self.result.respawns.get(n, 0) + 1
                del self._exited_at[n]
                self.say(f"pkm launch: {n} respawned (pid {self.procs.procs[n].pid})")
        return True

    def _read_state(self, tries: int = 1, wait: float = 2.0) -> Any:
        """The simulator's state (None without an answer), its sim time, step and status into the result."""
        from pkm_msgs.srv import GetSimulationState

        st = self.call(self.get_state, GetSimulationState.Request(), wait=wait, tries=tries)
        if st is not None:
            self.result.sim_time = st.sim_time.sec + st.sim_time.nanosec * 1e-9
            self.result.steps = int(st.step)
            self.result.sim_status = st.message
        return st

    def poll_state(self) -> bool:
        """Ask the simulator's state once; True once it has finished (reached end_time, or failed)."""
        from pkm_msgs.srv import GetSimulationState

        st = self._read_state(wait=1.0)
        if st is None or st.state != GetSimulationState.Response.STATE_FINISHED:
            return False
        self.result.finished = True
        self.result.message = st.message
        if st.failure:  # stopped on an error, not at end_time
            self.result.failed = True
            self.result.message = f"simulator failed: {st.failure}"
        return True

    def wind_down(self) -> None:
        """Stopped before the end (Ctrl-C, kill, timeout, a node gone): pause the simulator so that
        nothing more is published, let the recorder take every message up to its last step, and
        report that step (the simulator's own count, asked once the traffic has stopped)."""
        from pkm_msgs.srv import SetSimulationState

        if self.result.finished or not self.procs.alive().get("simulator", False):
            return
        paused = self.call(self.set_state, SetSimulationState.Request(state=SetSimulationState.Request.STATE_PAUSED),
                           tries=3)
        if paused is None or not paused.success:
            return
        for _ in range(2):  # again after the drain: a step that was under way when the pause came
            st = self._read_state(tries=3)
            if st is None or self.plan.record is None:
                return
            self.launch_recorder.wait_until_quiet(st.sim_time.sec * 1_000_000_000 + st.sim_time.nanosec)


_REQUEST_FIELDS = {f.name for f in fields(LaunchRequest)}
_SUPERVISION_FIELDS = {f.name for f in fields(Supervision)}


def launch(scenario: str | os.PathLike | None = None, **options: Any) -> LaunchResult:
    """Run the node set of ``scenario`` as processes (the package docstring) until the simulation
    finishes (``exit_when_finished``), a stop (Ctrl-C, ``stop_event``), a node's exit or the
    ``timeout``.  ``options``: the fields of :class:`~.plan.LaunchRequest` (what runs) and of
    :class:`Supervision` (how the call follows it)."""
    unknown = sorted(set(options) - _REQUEST_FIELDS - _SUPERVISION_FIELDS)
    if unknown:
        raise TypeError(f"launch() got an unexpected keyword argument {unknown[0]!r}")
    request = LaunchRequest(**{k: v for k, v in options.items() if k in _REQUEST_FIELDS})
    supervision = Supervision(**{k: v for k, v in options.items() if k in _SUPERVISION_FIELDS})
    return LaunchRun(plan_launch(scenario, request), supervision).run()
