"""``pkm``: the project's command line, standing in for the ros2cli verbs that cannot be
installed from PyPI (ros2 launch / topic / param / bag; the simulator's services through
``pkm sim`` and ``pkm disturb``).

    pkm launch [SCENARIO] [--record BAG_DIR] [--until SIM_SECONDS] [--set NODE.PARAM=VALUE] [--namespace NS]
               [--keep-running] [--log-dir LOG_DIR] [--respawn [NODE ...]] [--respawn-delay S] [--cpu-layout auto|off]
               [--no-planner] [--start-paused]
    pkm move X Y ALPHA [--duration S] [--strategy NAME] [--zeta Z1 Z2 Z3] [--allow-singular]
    pkm topic list [-t] [--wait S] | echo TOPIC [-n N] [--wait S] | hz TOPIC [--duration S] [--wait S]
    pkm disturb [--fx N] [--fy N] [--mz N_M] [--start S] [--duration S] [--ramp S] | --clear [--id ID]
    pkm sim state | pause | play | stop | step N [--wait] [--timeout S] | reset [X Y ALPHA] [--zeta Z1 Z2 Z3]
            [--branches S1 S2 S3]
    pkm param get NODE NAME | set NODE NAME VALUE [NAME VALUE ...] | list NODE
    pkm bag record BAG_DIR [--topics ...] [--until SIM_SECONDS] [--duration S] | info BAG_DIR | reindex BAG_DIR
    pkm experiment ...            (python -m pkm_tools.experiment)
    pkm sweep STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--resume] [--limit N]
    pkm sweep report DIR          (design studies on Dask: pkm_tools.sweep)

Arguments are checked before anything is sent (one line, exit status 2; the service field
ranges are :mod:`pkm_sim.service_limits`, which the simulator applies too); negative
numbers are values (``pkm param set controller rotary.u_clamp_min -.inf``).

Every command talks to the node set over DDS (ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE as usual; ``--domain-id`` overrides the first).
``--namespace NS`` (on any command) addresses the node set of ``pkm launch --namespace NS``:
relative topic, service and node names resolve under NS, and ``/clock``, ``/tf``,
``/tf_static``, ``/diagnostics`` are the set's remapped ones (``/NS/clock`` ...), as its
nodes see them.
"""
from __future__ import annotations

import argparse
import array
import math
import re
import sys
import time
from typing import Any, Callable, Sequence

__all__ = ["main", "build_parser", "message_to_yaml"]


def _ns(a: argparse.Namespace) -> str:
    """The validated ``--namespace`` ("" = root); a bad one is a one-line error."""
    from pkm_ros.names import normalize_namespace

    return normalize_namespace(getattr(a, "namespace", None), "--namespace")


def _ctx(domain_id: int | None):
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    return ctx


def _node(ctx: Any, name: str):
    from rclpy.node import Node

    return Node(name, context=ctx, start_parameter_services=False)


#: s a fresh client waits, once the service is ready, before a request that must not be sent
#: twice (the server may not have matched its response reader yet: pkm_ros.service_call)
_SETTLE_S = 0.25
#: s between the sends of a request that means the same sent twice (a query, a value to set)
_RESEND_S = 1.0


def _call(ctx: Any, srv_type: Any, name: str, req: Any, timeout: float = 5.0, repeatable: bool = False) -> Any:
    """Call service ``name`` and return its answer within ``timeout`` s (SystemExit otherwise).

    ``repeatable``: the request may reach the server twice (a query, a value to set): it is sent
    again every :data:`_RESEND_S` s without an answer, the first answer wins.  Otherwise it is
    sent once, :data:`_SETTLE_S` s after the service is ready.
    """
    import rclpy

    from pkm_ros.service_call import first_answer

    node = _node(ctx, "pkm_cli")
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        cli = node.create_client(srv_type, name)
        t0 = time.monotonic()
        while not cli.service_is_ready():
            if time.monotonic() - t0 > timeout:
                raise SystemExit(f"pkm: service {name} not available (is the node set running in this domain?)")
            ex.spin_once(timeout_sec=0.05)
        if not repeatable:
            t1 = time.monotonic()
            while time.monotonic() - t1 < _SETTLE_S:
                ex.spin_once(timeout_sec=0.05)
        res = first_answer(cli, req, timeout, _RESEND_S if repeatable else None, lambda: ex.spin_once(timeout_sec=0.05))
        if res is None:
            raise SystemExit(f"pkm: no answer from {name} within {timeout:g} s")
        return res
    finally:
        ex.shutdown()
        node.destroy_node()


# ----------------------------------------------------------------------------- messages as text
def _plain(v: Any) -> Any:
    if hasattr(v, "get_fields_and_field_types"):
        return {k: _plain(getattr(v, k)) for k in v.get_fields_and_field_types()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, array.array) or hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, bytes):
        return list(v)
    return v


def message_to_yaml(msg: Any) -> str:
    """A message as YAML (like ``ros2 topic echo``)."""
    import yaml

    return yaml.safe_dump(_plain(msg), sort_keys=False, default_flow_style=None, width=120).rstrip()


# ----------------------------------------------------------------------------- launch
def cmd_launch(a: argparse.Namespace) -> int:
    from .launch import launch

    overrides: dict[str, dict[str, Any]] = {}
    for item in a.set or []:
        key, _, value = item.partition("=")
        node, _, pname = key.partition(".")
        if not pname or not value:
            raise SystemExit(f"pkm launch: --set {item!r}: expected NODE.PARAM=VALUE, e.g. controller.rotary.p=100")
        import yaml

        overrides.setdefault(node, {})[pname] = yaml.safe_load(value)
    r = launch(a.scenario, record=a.record, until=a.until, overrides=overrides, domain_id=a.domain_id,
               log_dir=a.log_dir, exit_when_finished=not a.keep_running, namespace=_ns(a),
               respawn=None if a.respawn is None else (a.respawn or ["all"]), respawn_delay=a.respawn_delay,
               cpu_layout=a.cpu_layout, planner=not a.no_planner, start_paused=a.start_paused)
    word = "failed" if r.failed else "finished" if r.finished else "stopped"
    print(f"pkm launch: {word} at t = {r.sim_time:.6f} s after {r.steps} steps "
          f"({r.wall_time:.1f} s wall{'; ' + r.message if r.message else ''})", file=sys.stderr)
    if r.bag:
        print(f"pkm launch: bag {r.bag}: {sum(r.counts.values())} messages", file=sys.stderr)
    if r.foreign:
        print(f"pkm launch: not recorded: {r.foreign}", file=sys.stderr)
    bad = {n: c for n, c in r.returncodes.items() if c not in (0, None, -2, 130)}
    if bad:
        print(f"pkm launch: node exit codes {bad}", file=sys.stderr)
    return 0 if (r.finished or r.interrupted) and not bad and not r.failed else 1


# ----------------------------------------------------------------------------- topic
def _discover(node: Any, topic: str, timeout: float) -> str:
    """The type of ``topic`` from the ROS graph (the middleware updates it in the background)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        time.sleep(0.05)
    raise SystemExit(f"pkm topic: {topic} not found within {timeout:g} s")


def _echo_qos(node: Any, topic: str) -> Any:
    """The QoS ``pkm topic echo`` subscribes with: that of the loop topics, transient local where every
    publisher offers it (``tf_static``, ``pkm/disturbance``: the last message, sent before the echo
    started, comes too), as ``ros2 topic echo`` adapts its QoS to the publishers'."""
    from rclpy.qos import DurabilityPolicy

    from pkm_ros.interfaces import control_qos

    qos = control_qos(100)
    offered = node.get_publishers_info_by_topic(topic)
    if offered and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in offered):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def _wait_matched(sub: Any, timeout: float) -> None:
    t0 = time.monotonic()
    while sub.get_publisher_count() < 1 and time.monotonic() - t0 < timeout:
        time.sleep(0.02)


def cmd_topic(a: argparse.Namespace) -> int:
    import rclpy

    from pkm_ros.interfaces import control_qos
    from pkm_ros.wait_set_loop import spin_node
    from pkm_ros.wait_set_node import WaitSetNode

    from pkm_ros.names import resolve_topic

    from .bag import import_type

    ns = _ns(a)
    ctx = _ctx(a.domain_id)
    try:
        if a.verb == "list":
            node = _node(ctx, "pkm_topic")
            ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            t0 = time.monotonic()
            while time.monotonic() - t0 < a.wait:
                ex.spin_once(timeout_sec=0.05)
            for name, types in sorted(node.get_topic_names_and_types()):
                if ns and not name.startswith(ns + "/"):  # the namespace's topics (its clock is one)
                    continue
                print(f"{name} [{', '.join(types)}]" if a.show_types else name)
            ex.shutdown()
            node.destroy_node()
            return 0
        topic = resolve_topic(a.topic, ns)
        node = WaitSetNode("pkm_topic", fast_path=True, context=ctx, start_parameter_services=False)
        tname = _discover(node, topic, a.wait)
        cls = import_type(tname)
        if a.verb == "echo":
            n = {"count": 0}

            def on_msg(m: Any) -> None:
                if a.count and n["count"] >= a.count:
                    return
                print(message_to_yaml(m) + "\n---", flush=True)
                n["count"] += 1

            _wait_matched(node.hot_subscription(cls, topic, on_msg, _echo_qos(node, topic)), a.wait)
            spin_node(node, until=lambda: bool(a.count) and n["count"] >= a.count)
            node.destroy_node()
            return 0
        # hz: raw messages, wall rate and (for stamped messages) sim-time rate
        import struct

        stamps: list[tuple[float, int | None]] = []
        stamped = "header" in getattr(cls, "get_fields_and_field_types", lambda: {})() or tname.endswith("/Clock")

        def on_raw(data: bytes) -> None:
            s = None
            if stamped and len(data) >= 12:
                sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                s = sec * 1_000_000_000 + nsec
            stamps.append((time.monotonic(), s))

        _wait_matched(node.hot_subscription(cls, topic, on_raw, control_qos(1000), raw=True), a.wait)
        # --duration counts from the first message, which may come some s after the match (a writer
        # discovers a new reader later than the reader discovers it); that wait is bounded by --wait
        first_by = time.monotonic() + a.wait
        state: dict[str, Any] = {"last": time.monotonic(), "i": 0, "end": None}

        def report() -> bool:
            now = time.monotonic()
            if a.duration and state["end"] is None and stamps:
                state["end"] = stamps[0][0] + a.duration
            if now - state["last"] >= 1.0:
                new = stamps[state["i"]:]
                state["i"] = len(stamps)
                if len(new) >= 2:
                    w = (len(new) - 1) / (new[-1][0] - new[0][0])
                    line = f"{topic}: {w:.1f} msgs per wall s over {len(new)} msgs"
                    if new[0][1] is not None and new[-1][1] is not None and new[-1][1] > new[0][1]:
                        line += f", {(len(new) - 1) / ((new[-1][1] - new[0][1]) * 1e-9):.1f} per sim s"
                    print(line, flush=True)
                else:
                    print(f"{topic}: {len(new)} msgs in the last second", flush=True)
                state["last"] = now
            if a.duration and not stamps and now >= first_by:
                return True
            return state["end"] is not None and now >= state["end"]

        spin_node(node, until=report)
        node.destroy_node()
        if a.duration and not stamps:
            print(f"pkm topic hz: no message on {topic} within {a.wait:g} s", file=sys.stderr)
            return 1
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        rclpy.try_shutdown(context=ctx)


# ----------------------------------------------------------------------------- services
def cmd_disturb(a: argparse.Namespace) -> int:
    import rclpy

    from pkm_msgs.srv import ClearDisturbance, InjectDisturbance
    from pkm_ros.names import resolve_name
    from pkm_ros.interfaces import SERVICES

    from pkm_sim.service_limits import check_disturbance, check_disturbance_id

    why = (check_disturbance_id(a.id) if a.clear else
           check_disturbance((a.fx, a.fy, a.fz), (a.mx, a.my, a.mz), a.start, a.duration, a.ramp))
    if why:  # refused before anything is sent (the simulator checks the same, and max_force / max_torque)
        raise ValueError(f"disturb: {why}")
    ns = _ns(a)
    ctx = _ctx(a.domain_id)
    try:
        if a.clear:
            r = _call(ctx, ClearDisturbance, resolve_name(SERVICES["clear_disturbance"], ns), ClearDisturbance.Request(id=a.id))
            print(f"success: {r.success}\nmessage: {r.message}\ncleared: {r.cleared}")
            return 0 if r.success else 1
        req = InjectDisturbance.Request()
        req.wrench.force.x, req.wrench.force.y, req.wrench.torque.z = a.fx, a.fy, a.mz
        req.wrench.force.z, req.wrench.torque.x, req.wrench.torque.y = a.fz, a.mx, a.my
        req.start_time, req.duration, req.ramp = a.start, a.duration, a.ramp
        r = _call(ctx, InjectDisturbance, resolve_name(SERVICES["inject_disturbance"], ns), req)
        print(f"success: {r.success}\nmessage: {r.message}\nid: {r.id}")
        return 0 if r.success else 1
    finally:
        rclpy.try_shutdown(context=ctx)


def cmd_sim(a: argparse.Namespace) -> int:
    import rclpy

    from pkm_msgs.srv import GetSimulationState, ResetSimulation, SetSimulationState, StepSimulation
    from pkm_ros.names import resolve_name
    from pkm_ros.interfaces import SERVICES

    ns = _ns(a)
    ctx = _ctx(a.domain_id)
    try:
        if a.verb == "state":
            r = _call(ctx, GetSimulationState, resolve_name(SERVICES["get_simulation_state"], ns), GetSimulationState.Request(),
                      repeatable=True)
            import yaml

            R = GetSimulationState.Response
            names = {R.STATE_STOPPED: "stopped", R.STATE_PLAYING: "playing", R.STATE_PAUSED: "paused",
                     R.STATE_QUITTING: "quitting", R.STATE_FINISHED: "finished"}
            print(yaml.safe_dump({"state": names.get(r.state, r.state),
                                  "sim_time": round(r.sim_time.sec + r.sim_time.nanosec * 1e-9, 9),
                                  "step": int(r.step), "mode": r.mode, "message": r.message},
                                 sort_keys=False, width=1000).rstrip())
            return 0
        if a.verb in ("pause", "play", "stop"):
            S = SetSimulationState.Request
            st = {"pause": S.STATE_PAUSED, "play": S.STATE_PLAYING, "stop": S.STATE_STOPPED}[a.verb]
            r = _call(ctx, SetSimulationState, resolve_name(SERVICES["set_simulation_state"], ns),
                      SetSimulationState.Request(state=st), repeatable=True)
        elif a.verb == "step":
            r = _call(ctx, StepSimulation, resolve_name(SERVICES["step_simulation"], ns),
                      StepSimulation.Request(steps=a.steps, wait_until_done=a.wait), timeout=a.timeout)
        else:
            if len(a.pose) not in (0, 3):
                raise ValueError(f"sim reset: pose {a.pose}: valid: none (the simulator's initial_pose) or X Y ALPHA "
                                 "(m, m, rad)")
            req = ResetSimulation.Request(pose=list(a.pose), zeta=list(a.zeta or []), branches=list(a.branches or []))
            r = _call(ctx, ResetSimulation, resolve_name(SERVICES["reset_simulation"], ns), req)
        print(f"success: {r.success}\nmessage: {r.message}")
        return 0 if r.success else 1
    finally:
        rclpy.try_shutdown(context=ctx)


def cmd_param(a: argparse.Namespace) -> int:
    import rclpy
    import yaml
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rclpy.parameter import Parameter

    from pkm_ros.names import node_fqn

    node = a.node if a.node.startswith("/") else node_fqn(a.node, _ns(a))
    ctx = _ctx(a.domain_id)
    try:
        if a.verb == "list":
            r = _call(ctx, ListParameters, f"{node}/list_parameters", ListParameters.Request(), repeatable=True)
            print("\n".join(sorted(r.result.names)))
            return 0
        if a.verb == "get":
            r = _call(ctx, GetParameters, f"{node}/get_parameters", GetParameters.Request(names=[a.name]),
                      repeatable=True)
            if not r.values:
                print(f"parameter {a.name!r} not found on {node}", file=sys.stderr)
                return 1
            print(Parameter.from_parameter_msg(
                __import__("rcl_interfaces.msg", fromlist=["Parameter"]).Parameter(name=a.name, value=r.values[0])).value)
            return 0
        from rcl_interfaces.srv import DescribeParameters

        from pkm_ros.parameters import coerce_parameter_value, nearest_name

        if len(a.more) % 2:
            print(f"pkm param set: {a.more[-1]!r} has no value: valid: NAME VALUE pairs", file=sys.stderr)
            return 2
        params = []
        for name, text in [(a.name, a.value), *zip(a.more[0::2], a.more[1::2])]:
            value = yaml.safe_load(text)
            d = _call(ctx, DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=[name]),
                      repeatable=True)
            ptype = d.descriptors[0].type if d.descriptors else 0
            if ptype == 0:  # PARAMETER_NOT_SET: the node has no such parameter
                names = _call(ctx, ListParameters, f"{node}/list_parameters", ListParameters.Request(),
                              repeatable=True).result.names
                print(f"pkm param set: node {node} has no parameter {name!r}{nearest_name(name, names)}",
                      file=sys.stderr)
                return 2
            try:  # the declared type where the conversion is exact (100 -> 100.0), else the type in words
                value = coerce_parameter_value(name, value, ptype)
            except ValueError as exc:
                print(f"pkm param set: {exc}", file=sys.stderr)
                return 2
            params.append(Parameter(name, value=value).to_parameter_msg())
        if len(params) > 1:  # one request, checked and applied together (path.poses with path.durations ...)
            from rcl_interfaces.srv import SetParametersAtomically

            res = _call(ctx, SetParametersAtomically, f"{node}/set_parameters_atomically",
                        SetParametersAtomically.Request(parameters=params), repeatable=True).result
        else:
            res = _call(ctx, SetParameters, f"{node}/set_parameters", SetParameters.Request(parameters=params),
                        repeatable=True).results[0]
        print("Set parameter successful" if res.successful else f"Setting parameter failed: {res.reason}")
        return 0 if res.successful else 1
    finally:
        rclpy.try_shutdown(context=ctx)


# ----------------------------------------------------------------------------- bag
def cmd_bag(a: argparse.Namespace) -> int:
    from .bag import bag_info
    from .bag_reindex import BagError, reindex

    try:
        if a.verb == "info":
            print(bag_info(a.bag))
            return 0
        if a.verb == "reindex":
            print(f"pkm bag reindex: {reindex(a.bag).summary()}")
            print(bag_info(a.bag))
            return 0
    except BagError as exc:  # not a bag (2) or a damaged one (1): one line
        print(f"pkm bag {a.verb}: {exc}", file=sys.stderr)
        return exc.exit_code
    import rclpy

    from pkm_ros.wait_set_loop import spin_node
    from pkm_ros.wait_set_node import WaitSetNode

    from .bag import Recorder, default_topics, lower_thread_priorities, restore_thread_priorities

    from pkm_ros.interfaces import INPUT_TOPICS, TOPICS
    from pkm_ros.names import node_fqn, resolve_topic

    from .bag import check_new_bag
    from .launch import NODE_MODULES

    ns = _ns(a)
    topics = default_topics(a.topics or None, namespace=ns)
    check_new_bag(a.bag, "bag record")  # before anything: the old bag stays as it is
    ctx = _ctx(a.domain_id)
    node = WaitSetNode("pkm_bag_record", fast_path=True, context=ctx, start_parameter_services=False)
    rec = Recorder(a.bag, topics, own_nodes=[node_fqn(n, ns) for n in NODE_MODULES],
                   open_topics=[resolve_topic(TOPICS[k], ns) for k in INPUT_TOPICS])  # a user's commands
    rec.attach(node)
    batched = lower_thread_priorities(0, batch=True)  # as pkm launch --record: it must not preempt the loop
    until_ns = None if a.until is None else int(round(a.until * 1e9))
    t_end = None if a.duration is None else time.monotonic() + a.duration
    print(f"pkm bag record: {a.bag}: {len(topics)} topics; Ctrl-C to stop", file=sys.stderr)
    try:
        spin_node(node, until=lambda: (until_ns is not None and rec.clock_ns >= until_ns)
                  or (t_end is not None and time.monotonic() >= t_end))
        if until_ns is not None:  # the messages of the last step are on their way
            t0 = time.monotonic()
            spin_node(node, until=lambda: time.monotonic() - t0 > 0.5)
    except KeyboardInterrupt:
        pass
    finally:
        rec.close()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        restore_thread_priorities(batched)
    print(f"pkm bag record: {sum(rec.counts.values())} messages", file=sys.stderr)
    if rec.left_out():
        print(f"pkm bag record: not recorded: {rec.left_out()}", file=sys.stderr)
    return 0


def cmd_move(a: argparse.Namespace) -> int:
    from .move import move

    return move(a.x, a.y, a.alpha, duration=a.duration, strategy=a.strategy, zeta=a.zeta or (),
                allow_singular=a.allow_singular, namespace=_ns(a), domain_id=a.domain_id)


def cmd_experiment(a: argparse.Namespace, rest: Sequence[str]) -> int:
    from pkm_tools.experiment.app import run_experiment

    return int(run_experiment(list(rest)) or 0)


# ----------------------------------------------------------------------------- parser
#: A number, negative ones included, as YAML writes it: -1, -1e-3, -.5, -.inf, -inf (argparse's own
#: pattern knows only -1 and -.5: every other negative value was taken for an option).
_NUMBER = re.compile(r"^-(\d+\.?\d*([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?|\.?(inf|Inf|INF|nan|NaN|NAN)|infinity)$")


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error on one line (exit 2) and negative numbers taken as values."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NUMBER
        self.subcommands: dict[str, _Parser] = {}  # name -> parser of each sub-command

    def add_subparsers(self, **kwargs: Any) -> Any:
        action = super().add_subparsers(**kwargs)
        self.subcommands = action.choices  # filled by action.add_parser (parsers of this class)
        return action

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(text: str) -> float:
    """A float from Python's or YAML's spelling (``-.inf``, ``.nan`` as well as ``-inf``, ``nan``)."""
    return float(text.replace(".inf", "inf").replace(".Inf", "inf").replace(".nan", "nan").replace(".NaN", "nan"))


def _ranged(kind: Callable[[str], Any], lo: float | None = None, hi: float | None = None, *,
            open_lo: bool = False, what: str = "") -> Callable[[str], Any]:
    """An argparse type: ``kind`` of the text, finite, in [lo, hi] (lo excluded with ``open_lo``)."""
    def conv(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r}; valid: a finite number{' ' + what if what else ''}")
        if (lo is not None and (v <= lo if open_lo else v < lo)) or (hi is not None and v > hi):
            rng = f"{'(' if open_lo else '['}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
            raise argparse.ArgumentTypeError(f"{text!r}; valid: {'an integer' if kind is int else 'a number'} in "
                                             f"{rng}{' ' + what if what else ''}")
        return v
    return conv


def _checked(kind: Callable[[str], Any], check: Callable[[Any], str | None]) -> Callable[[str], Any]:
    """An argparse type: ``kind`` of the text, then a check of :mod:`pkm_sim.service_limits`."""
    def conv(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        why = check(v)
        if why:
            raise argparse.ArgumentTypeError(why)
        return v
    return conv


def _finite(text: str) -> float:
    return _ranged(_number)(text)


def build_parser() -> argparse.ArgumentParser:
    from pkm_sim.service_limits import check_disturbance_id, check_steps

    p = _Parser(prog="pkm", description=__doc__.split("\n\n")[0],
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain-id", type=_ranged(int, 0, 232), default=None,
                   help="ROS_DOMAIN_ID, 0-232 (default: the environment's)")
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("launch", help="start simulator, planner and controller as processes")
    s.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML (ROS 2 parameter file) or a name in config/scenarios (default paper_3prrr)")
    s.add_argument("--record", metavar="BAG_DIR", help="record every topic into a new rosbag2 MCAP bag")
    s.add_argument("--until", metavar="SIM_SECONDS", type=_ranged(_number, 0.0, 1e9, open_lo=True, what="s"),
                   help="stop at this sim time (s, > 0); replaces the scenario's end_time (earlier or later)")
    s.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE",
                   help="override a parameter, e.g. --set controller.feedforward=true (repeatable)")
    s.add_argument("--log-dir", help="write each node's output to LOG_DIR/<node>.log")
    s.add_argument("--keep-running", action="store_true", help="do not exit when the simulation finishes")
    s.add_argument("--respawn", nargs="*", metavar="NODE", default=None,
                   help="restart these nodes (planner, controller; none given: both) when their process exits; "
                        "default: the scenario's launcher section (the simulator is never respawned)")
    s.add_argument("--respawn-delay", type=float, metavar="S", default=None,
                   help="wall s between a node's exit and its restart (default: the scenario's, else 1)")
    s.add_argument("--no-planner", action="store_true",
                   help="leave the planner out: the controller follows trajectory_msgs/JointTrajectory on "
                        "pkm/joint_trajectory (a planner of your own)")
    s.add_argument("--start-paused", action="store_true", help="start paused (pkm sim play starts the simulation)")
    s.add_argument("--cpu-layout", choices=("auto", "off"), default=None,
                   help="auto: recording a realtime run on 2-3 CPUs, simulator and controller share one CPU, planner "
                        "and recorder the others (docs/ros.md); off: the OS places them (default: the scenario's, "
                        "else auto)")

    s = sub.add_parser("topic", help="list, echo or measure topics")
    tv = s.add_subparsers(dest="verb", required=True)
    t = tv.add_parser("list")
    t.add_argument("-t", "--show-types", action="store_true")
    t.add_argument("--wait", type=_ranged(_number, 0.0), default=1.5, help="s of discovery (default 1.5)")
    t = tv.add_parser("echo")
    t.add_argument("topic")
    t.add_argument("-n", "--count", type=_ranged(int, 0), default=0, help="stop after N messages (0: never)")
    t.add_argument("--wait", type=_ranged(_number, 0.0), default=5.0, help="s to wait for the topic (default 5)")
    t = tv.add_parser("hz")
    t.add_argument("topic")
    t.add_argument("--duration", type=_ranged(_number, 0.0, open_lo=True), default=None,
                   help="stop this many wall s after the first message")
    t.add_argument("--wait", type=_ranged(_number, 0.0), default=5.0,
                   help="s to wait for the topic and, with --duration, for its first message (default 5)")

    s = sub.add_parser("disturb", help="inject (or clear) a disturbance wrench on the end effector")
    s.add_argument("--fx", type=_finite, default=0.0, help="N")
    s.add_argument("--fy", type=_finite, default=0.0, help="N")
    s.add_argument("--mz", type=_finite, default=0.0, help="N m")
    s.add_argument("--fz", type=_finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--mx", type=_finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--my", type=_finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--start", type=_finite, default=0.0,
                   help="s of sim time, <= 1e9 (default 0: now; a window that would end before now is refused)")
    s.add_argument("--duration", type=_finite, default=-1.0,
                   help="s at full value, > 0 (default, or < 0: until cleared; 0 is refused)")
    s.add_argument("--ramp", type=_finite, default=0.0, help="s of linear ramp in and out, 0-100 (default 0)")
    s.add_argument("--clear", action="store_true", help="clear disturbances instead")
    s.add_argument("--id", type=_checked(int, check_disturbance_id), default=0,
                   help="with --clear: the id to clear (default 0 = all)")

    s = sub.add_parser("sim", help="simulation control: state, pause, play, stop (pause + reset), step N, reset")
    sv = s.add_subparsers(dest="verb", required=True)
    for v in ("state", "pause", "play", "stop"):
        sv.add_parser(v)
    t = sv.add_parser("reset", help="back to t = 0 at rest, at the simulator's initial pose or at X Y ALPHA")
    t.add_argument("pose", nargs="*", type=_finite, metavar="X Y ALPHA", help="m, m, rad (default: initial_pose)")
    t.add_argument("--zeta", nargs=3, type=_finite, metavar="Z", help="m, slider positions (default: initial_zeta)")
    t.add_argument("--branches", nargs=3, type=_ranged(int, -1, 1), metavar="S",
                   help="IK working mode per chain, +1 or -1 (default: the simulator's branches)")
    t = sv.add_parser("step")
    t.add_argument("steps", type=_checked(int, check_steps), help="control periods, 1-1000000000")
    t.add_argument("--wait", action="store_true", help="return once the steps were taken")
    t.add_argument("--timeout", type=_ranged(_number, 0.0, open_lo=True), default=60.0,
                   help="with --wait: wall s to wait for the answer")

    s = sub.add_parser("param", help="get, set or list a node's parameters")
    pv = s.add_subparsers(dest="verb", required=True)
    t = pv.add_parser("list")
    t.add_argument("node")
    t = pv.add_parser("get")
    t.add_argument("node")
    t.add_argument("name")
    t = pv.add_parser("set")
    t.add_argument("node")
    t.add_argument("name")
    t.add_argument("value", help="YAML value, e.g. 100.0, true, [1, 2, 3], -.inf (converted to the parameter's "
                   "declared type where that is exact: 100 -> 100.0)")
    t.add_argument("more", nargs="*", metavar="NAME VALUE",
                   help="more parameters, set with the first in one atomic request (path.poses with path.durations "
                        "and path.holds)")

    s = sub.add_parser("move", help="send the planner a goal (pkm/move_to) and follow it: exit 0 reached, 1 aborted, "
                                    "2 rejected; Ctrl-C cancels it")
    s.add_argument("x", type=_finite, help="m")
    s.add_argument("y", type=_finite, help="m")
    s.add_argument("alpha", type=_finite, help="rad")
    s.add_argument("--duration", type=_ranged(_number, 0.0, 1e6, open_lo=True, what="s"), default=None,
                   help="s of the move (default: from the planner's goal.* velocity and acceleration limits)")
    s.add_argument("--strategy", default="", help="redundancy strategy of this goal (default: the planner's)")
    s.add_argument("--zeta", nargs=3, type=_finite, metavar="Z", help="m, strategy fixed: slider positions to move to")
    s.add_argument("--allow-singular", action="store_true",
                   help="accept a plan that crosses a type-II singularity (sliders that do not move)")

    s = sub.add_parser("bag", help="record or describe rosbag2 bags")
    bv = s.add_subparsers(dest="verb", required=True)
    t = bv.add_parser("record")
    t.add_argument("bag", help="new bag folder")
    t.add_argument("--topics", nargs="*", help="topic names or keys (default: every topic of the node set)")
    t.add_argument("--until", type=_ranged(_number, 0.0, open_lo=True), default=None, help="stop at this sim time (s)")
    t.add_argument("--duration", type=_ranged(_number, 0.0, open_lo=True), default=None,
                   help="stop after this many wall s")
    t = bv.add_parser("info")
    t.add_argument("bag")
    t = bv.add_parser("reindex", help="rebuild metadata.yaml and the MCAP index of a bag whose recorder died "
                                      "(keeps every complete chunk of a truncated file)")
    t.add_argument("bag")

    sub.add_parser("experiment", help="the paper's experiment (python -m pkm_tools.experiment ...)", add_help=False)
    sub.add_parser("sweep", help="design studies on Dask (pkm sweep STUDY.yaml --out DIR | report DIR)", add_help=False)
    _add_namespace_option(p, skip={"experiment", "sweep", "info", "reindex"})
    return p


def _add_namespace_option(parser: _Parser, skip: set[str]) -> None:
    """``--namespace`` on ``parser`` and every sub-command that talks to a node set, at any
    level (``pkm --namespace r1 topic echo X`` = ``pkm topic echo X --namespace r1``)."""
    parser.add_argument("--namespace", metavar="NS", default=argparse.SUPPRESS,
                        help="ROS namespace of the node set (pkm launch --namespace NS); default: the root")
    for name, child in parser.subcommands.items():
        if name not in skip:
            _add_namespace_option(child, skip)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    i = 0
    while argv[i:i + 1] and argv[i] in ("--domain-id", "--namespace"):  # global options before the command
        i += 2
    if len(argv) > i and argv[i] == "experiment":  # its own options, passed through untouched
        return cmd_experiment(argparse.Namespace(), argv[i + 1:])
    if len(argv) > i and argv[i] == "sweep":  # its own options (pkm_tools.sweep.cli)
        from pkm_tools.sweep.cli import main as sweep_main

        return sweep_main(argv[i + 1:])
    a = build_parser().parse_args(argv)
    try:
        return {"launch": cmd_launch, "topic": cmd_topic, "disturb": cmd_disturb, "sim": cmd_sim,
                "param": cmd_param, "bag": cmd_bag, "move": cmd_move}[a.cmd](a)
    except KeyboardInterrupt:
        return 130
    except ValueError as exc:  # ConfigError etc.: one line, no traceback
        print(f"pkm: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
