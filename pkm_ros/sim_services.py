"""The simulator's six services (ROS glue): each request's fields as plain values to the cores,
their answer into the response.

``pkm/inject_disturbance`` and ``pkm/clear_disturbance`` go to the disturbance schedule
(:meth:`pkm_sim.disturbance.DisturbanceSchedule.request`, ``clear_request``);
``pkm/step_simulation``, ``pkm/set_simulation_state`` and ``pkm/get_simulation_state`` to the
run control (:class:`pkm_sim.run_control.RunControl`); ``pkm/reset_simulation`` and the
``STATE_STOPPED`` request to the node's reset.  A StepSimulation with ``wait_until_done`` is
answered once its steps are taken (:class:`pkm_ros.deferred_replies.DeferredReplies`), from the executor.
"""
from __future__ import annotations

import threading
from typing import Any, Callable

from pkm_msgs.srv import (ClearDisturbance, GetSimulationState, InjectDisturbance, ResetSimulation,
                          SetSimulationState, StepSimulation)

from pkm_sim.disturbance import DisturbanceSchedule

from .deferred_replies import DeferredReplies
from .interfaces import SERVICES
from .stamps import set_stamp
from .wait_set_node import WaitSetNode

__all__ = ["SimulationServices"]


class SimulationServices:
    """The services of the simulator ``node``, whose ``run`` (RunControl), ``stamp`` (ns), ``k``,
    ``mode`` and ``p`` (parameters: ``max_force``, ``max_torque``) they read under ``lock``.

    ``initial``: the start (pose, zeta, branches) an empty request field stands for; ``reset(pose,
    zeta, branches)`` -> (success, message) resets the node; ``kick()`` takes a step that may be
    taken now (after play or step); ``waiting()``: is the node waiting for the efforts answering
    its state?  The node calls :meth:`settle_soon` when ``run.must_settle()`` (any thread).
    """

    def __init__(self, node: WaitSetNode, lock: threading.RLock, schedule: DisturbanceSchedule,
                 initial: tuple[list, list, list], reset: Callable[..., tuple[bool, str]], kick: Callable[[], None],
                 waiting: Callable[[], bool]) -> None:
        self.node = node
        self._lock = lock
        self._schedule = schedule
        self._initial = initial
        self._reset = reset
        self._kick = kick
        self._waiting = waiting
        node.create_service(InjectDisturbance, SERVICES["inject_disturbance"], self._inject)
        node.create_service(ClearDisturbance, SERVICES["clear_disturbance"], self._clear)
        node.create_service(ResetSimulation, SERVICES["reset_simulation"], self._reset_request)
        self._step_replies = DeferredReplies(node.create_service(StepSimulation, SERVICES["step_simulation"],
                                                                 self._step))
        self._step_gc = node.create_guard_condition(self.settle)
        node.create_service(SetSimulationState, SERVICES["set_simulation_state"], self._set_state)
        node.create_service(GetSimulationState, SERVICES["get_simulation_state"], self._get_state)

    def settle_soon(self) -> None:
        """Have :meth:`settle` run on the executor (the replies must not go out from the fast loop)."""
        self._step_gc.trigger()

    def settle(self) -> None:
        """Answer the waiting StepSimulation requests whose steps were taken or can no longer be."""
        with self._lock:
            done = self.node.run.settle(self.node.stamp)
        for res, ok, message in done:
            res.success, res.message = ok, message
            self._step_replies.send(res)

    def _inject(self, req: InjectDisturbance.Request, res: InjectDisturbance.Response) -> Any:
        f, m, p = req.wrench.force, req.wrench.torque, self.node.p
        with self._lock:
            res.success, res.message, res.id = self._schedule.request(
                (f.x, f.y, f.z), (m.x, m.y, m.z), req.start_time, req.duration, req.ramp, self.node.stamp,
                p["max_force"], p["max_torque"])
        if res.success:
            self.node.get_logger().info(res.message)
        else:
            self.node.get_logger().warning(f"inject_disturbance {res.message}")
        return res

    def _clear(self, req: ClearDisturbance.Request, res: ClearDisturbance.Response) -> Any:
        with self._lock:
            res.success, res.message, res.cleared = self._schedule.clear_request(int(req.id))
        return res

    def _reset_request(self, req: ResetSimulation.Request, res: ResetSimulation.Response) -> Any:
        pose, zeta, br = self._initial
        with self._lock:
            res.success, res.message = self._reset(list(req.pose) if len(req.pose) else pose,
                                                   list(req.zeta) if len(req.zeta) else zeta,
                                                   [int(b) for b in req.branches] if len(req.branches) else br)
        return res

    def _step(self, req: StepSimulation.Request, res: StepSimulation.Response) -> Any:
        run = self.node.run
        with self._lock:
            n = int(req.steps)
            res.success, res.message, target = run.request_steps(n)
            if res.success:
                self._kick()
                if req.wait_until_done and run.steps_taken < target:
                    run.wait_for(target, n, res)  # answered by settle
                    self._step_replies.defer(res)
                elif req.wait_until_done:
                    res.message = run.taken_message(n, self.node.stamp)
        return res

    def _set_state(self, req: SetSimulationState.Request, res: SetSimulationState.Response) -> Any:
        R, run = SetSimulationState.Request, self.node.run
        with self._lock:
            if req.state == R.STATE_PLAYING:
                res.success, res.message = True, run.play()
                self._kick()
            elif req.state == R.STATE_PAUSED:
                res.success, res.message = True, run.pause(self.node.stamp)
            elif req.state == R.STATE_STOPPED:  # simulation_interfaces: paused and reset
                run.pause(self.node.stamp)
                ok, message = self._reset(*(list(v) for v in self._initial))
                res.success, res.message = ok, ("stopped: " + message) if ok else message
            else:
                res.success, res.message = False, (
                    f"rejected: state {req.state}; valid: STATE_STOPPED (0), STATE_PLAYING (1) or STATE_PAUSED (2)"
                    + (" (STATE_QUITTING is not supported: stop the process)" if req.state == R.STATE_QUITTING else ""))
        self.settle()
        return res

    def _get_state(self, req: GetSimulationState.Request, res: GetSimulationState.Response) -> Any:
        R, node = GetSimulationState.Response, self.node
        with self._lock:
            res.state = {"finished": R.STATE_FINISHED, "playing": R.STATE_PLAYING,
                         "paused": R.STATE_PAUSED}[node.run.state()]
            set_stamp(res.sim_time, node.stamp)
            res.step = node.k
            res.mode = node.mode
            res.success = True
            res.failure = node.run.failure
            res.message = node.run.status + ("; waiting for efforts" if self._waiting() else "")
        return res
