"""The simulator's six services: each request's fields as plain values to the
:class:`~pkm_sim.simulation_loop.SimulationLoop`, its answer into the response.

A StepSimulation with ``wait_until_done`` is answered once its steps are taken
(:class:`pkm_ros.deferred_replies.DeferredReplies`), from the executor.
"""
from __future__ import annotations

from typing import Any

from pkm_msgs.srv import (ClearDisturbance, GetSimulationState, InjectDisturbance, ResetSimulation,
                          SetSimulationState, StepSimulation)

from pkm_ros.deferred_replies import DeferredReplies
from pkm_ros.interfaces import SERVICES
from pkm_ros.stamps import set_stamp
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.simulation_loop import SimulationLoop

__all__ = ["SimulationServices"]

_RUN_STATES = {SetSimulationState.Request.STATE_PLAYING: "playing", SetSimulationState.Request.STATE_PAUSED: "paused",
               SetSimulationState.Request.STATE_STOPPED: "stopped"}  # STOPPED: paused and reset (simulation_interfaces)
_STATE_CODES = {"finished": GetSimulationState.Response.STATE_FINISHED, "playing": GetSimulationState.Response.STATE_PLAYING,
                "paused": GetSimulationState.Response.STATE_PAUSED}


class SimulationServices:
    """The services of the simulator ``node`` over its ``loop``."""

    def __init__(self, node: WaitSetNode, loop: SimulationLoop) -> None:
        self._logger = node.get_logger()
        self.loop = loop
        node.create_service(InjectDisturbance, SERVICES["inject_disturbance"], self._inject)
        node.create_service(ClearDisturbance, SERVICES["clear_disturbance"], self._clear)
        node.create_service(ResetSimulation, SERVICES["reset_simulation"], self._reset)
        self._step_replies = DeferredReplies(node.create_service(StepSimulation, SERVICES["step_simulation"],
                                                                 self._step))
        loop.settle_soon = node.create_guard_condition(self.settle).trigger  # replies go out from the executor
        node.create_service(SetSimulationState, SERVICES["set_simulation_state"], self._set_state)
        node.create_service(GetSimulationState, SERVICES["get_simulation_state"], self._get_state)

    def settle(self) -> None:
        """Answer the waiting StepSimulation requests whose steps were taken or cannot be taken any more."""
        for res, ok, message in self.loop.settle():
            res.success, res.message = ok, message
            self._step_replies.send(res)

    def _inject(self, req: InjectDisturbance.Request, res: InjectDisturbance.Response) -> Any:
        f, m = req.wrench.force, req.wrench.torque
        res.success, res.message, res.id = self.loop.inject_disturbance(
            (f.x, f.y, f.z), (m.x, m.y, m.z), req.start_time, req.duration, req.ramp)
        if res.success:
            self._logger.info(res.message)
        else:
            self._logger.warning(f"inject_disturbance {res.message}")
        return res

    def _clear(self, req: ClearDisturbance.Request, res: ClearDisturbance.Response) -> Any:
        res.success, res.message, res.cleared = self.loop.clear_disturbance(int(req.id))
        return res

    def _reset(self, req: ResetSimulation.Request, res: ResetSimulation.Response) -> Any:
        pose, zeta, br = self.loop.initial  # an empty field: the start's
        res.success, res.message = self.loop.reset_to(list(req.pose) if len(req.pose) else pose,
                                                      list(req.zeta) if len(req.zeta) else zeta,
                                                      [int(b) for b in req.branches] if len(req.branches) else br)
        return res

    def _step(self, req: StepSimulation.Request, res: StepSimulation.Response) -> Any:
        with self.loop.lock:  # held until the send is deferred: no settle in between
            res.success, res.message, held = self.loop.request_steps(int(req.steps), res, req.wait_until_done)
            if held:
                self._step_replies.defer(res)
        return res

    def _set_state(self, req: SetSimulationState.Request, res: SetSimulationState.Response) -> Any:
        state = _RUN_STATES.get(req.state)
        if state is None:
            res.success, res.message = False, (
                f"rejected: state {req.state}; valid: STATE_STOPPED (0), STATE_PLAYING (1) or STATE_PAUSED (2)"
                + (" (STATE_QUITTING is not supported: stop the process)"
                   if req.state == SetSimulationState.Request.STATE_QUITTING else ""))
        else:
            res.success, res.message = self.loop.set_run_state(state)
        self.settle()
        return res

    def _get_state(self, req: GetSimulationState.Request, res: GetSimulationState.Response) -> Any:
        st = self.loop.status()
        res.state = _STATE_CODES[st.state]
        set_stamp(res.sim_time, st.stamp_ns)
        res.step = st.step
        res.mode = st.mode
        res.success = True
        res.failure = st.failure
        res.message = st.message
        return res
