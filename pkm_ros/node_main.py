"""The process ``main`` of every node: init, the start-up checks, build, spin, and a clean shutdown
on SIGINT, SIGTERM or the launcher's death."""
from __future__ import annotations

import os
import sys
import threading
from typing import Callable, Sequence

import rclpy
from rcl_interfaces.srv import ListParameters
from rclpy.node import Node

from .parameters import nearest_name, unknown_parameter_overrides
from .ros_args import command_line_parameters, params_file_error
from .wait_set_loop import loop_summary, spin_node

__all__ = ["run_node_main"]


def _check_overrides(node: Node, args: Sequence[str]) -> None:
    """ValueError for a ``-p`` parameter the node does not declare; a warning for one from a file."""
    unknown = unknown_parameter_overrides(node)
    if not unknown:
        return
    declared = node.list_parameters([], ListParameters.Request.DEPTH_RECURSIVE).names
    cli = set(command_line_parameters(args))
    for name in unknown:
        if name in cli:
            raise ValueError(f"parameter {name!r} (-p): node {node.get_name()!r} has no such parameter"
                             f"{nearest_name(name, declared)}")
    for name in unknown:
        node.get_logger().warning(f"parameter {name!r} from a parameter file: node {node.get_name()!r} has no such "
                                  f"parameter, ignored{nearest_name(name, declared)}")


def _stop_on_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread: a node stops the same way
    (its clean shutdown) on Ctrl-C, ``kill``, the launcher's stop and the parent-death signal,
    at whatever point it has reached, and its context stays valid until that shutdown."""
    import signal

    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def _protect_clean_up() -> None:
    """From here on a second SIGINT is ignored (it must not break the clean-up) and SIGTERM
    ends the process (the launcher's next step for a node that does not exit), first writing
    every thread's stack to stderr: where a clean-up got stuck."""
    import faulthandler
    import signal

    for sig, action in ((signal.SIGINT, signal.SIG_IGN), (signal.SIGTERM, signal.SIG_DFL)):
        while True:
            try:
                signal.signal(sig, action)
                break
            except KeyboardInterrupt:  # signal.signal first delivers one still pending: it is this stop
                continue
    try:
        faulthandler.register(signal.SIGTERM, all_threads=True, chain=True)  # chain: then SIG_DFL ends it
    except (ValueError, OSError, RuntimeError):  # no usable stderr (closed, not a file)
        pass


def run_node_main(make_node: Callable[..., Node], args: Sequence[str] | None = None, *,
                  name: str | None = None) -> int:
    """The body of every node's ``main``: init, build, spin (the wait-set loop unless PKM_STANDARD_EXECUTOR=1), shut down.

    Errors in the parameters are reported on one line and exit with status 2 (no traceback):
    a value out of range or of the wrong type, a parameter given with ``-p`` that the node
    does not declare (the nearest name is suggested; one from a parameter file is a warning,
    since a ``/**`` section serves every node), a missing ``--params-file``, a file that is not
    valid YAML (its line and column), an unreadable file.  ``name``: the node's name before the
    remaps; a live node of the same fully qualified name on the domain stops the start before the
    node is built, on one line with status 2 (:mod:`pkm_ros.live_nodes`).
    Under ``pkm launch`` the node also stops when the launcher dies (:mod:`pkm_ros.parent_death`).
    SIGINT and SIGTERM stop it cleanly (status 0) at any point, while it is built too.
    """
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        _stop_on_signals()
    try:
        return _run_node(make_node, args, main_thread, name)
    except KeyboardInterrupt:  # stopped before there was a node: at follow_parent, in rclpy.init
        return 0


def _run_node(make_node: Callable[..., Node], args: Sequence[str] | None, main_thread: bool,
              name: str | None) -> int:
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    from .live_nodes import NAMES_CHECKED_ENV, already_running, live_nodes
    from .parent_death import follow_parent

    follow_parent()

    argv = list(sys.argv[1:] if args is None else args)
    why = params_file_error(argv)
    if why:
        print(f"[ERROR] {why}", file=sys.stderr, flush=True)
        return 2
    try:
        # rclpy's own handlers off: they shut the context down from a signal thread at any moment,
        # so a Ctrl-C while the node is built would fail its next create_publisher (exit 1)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's argument errors (a missing --params-file ...)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"[ERROR] bad ROS arguments: {first}", file=sys.stderr, flush=True)
        return 2
    node = None
    code = 0
    try:
        if name is not None and os.environ.get(NAMES_CHECKED_ENV) != "1":
            running = live_nodes(None, probe=name)  # before the node exists: it would join the other set
            if running:
                print(f"[ERROR] {already_running(running, rclpy.get_default_context().get_domain_id())}",
                      file=sys.stderr, flush=True)
                return 2
        fast = os.environ.get("PKM_STANDARD_EXECUTOR", "") not in ("1", "true", "yes")
        node = make_node(fast_path=fast)
        _check_overrides(node, argv)
        spin_node(node)
    except KeyboardInterrupt:
        pass
    except rclpy.executors.ExternalShutdownException:
        pass
    except (ValueError, ParameterException) as exc:
        print(f"[ERROR] {exc}", file=sys.stderr, flush=True)
        code = 2
    except OSError as exc:  # e.g. robot:= a folder
        print(f"[ERROR] cannot read {exc.filename!r}: {exc.strerror or exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if main_thread:
            _protect_clean_up()
        if node is not None:
            line = loop_summary(node)
            if line:
                try:
                    node.get_logger().info(line)
                except Exception:  # noqa: BLE001 - logging may be shut down already
                    print(line, flush=True)
            close = getattr(node, "close", None)
            if close:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code
