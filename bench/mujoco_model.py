"""An MJCF model of the planar (P)RRR manipulators for the MuJoCo comparison (benchmark only).

Same mechanism, same inertia as :mod:`pkm_sim.dynamics` (paper Tables 1-2, docs/model.md):

* chain i: a body "slider_i" at the middle of linear actuator i, a = a e(gamma_i + pi/2),
  on a slide joint along e(gamma_i) (zeta_i; locked chains get no slide joint), carrying
  the 0.6 kg point mass at A_i (it translates only);
* "link2_i" on a hinge at A_i (theta_i, absolute because its parent does not rotate): a
  uniform rod of l2, 0.16 kg, centre of mass at l2/2, I = m l2^2 / 12;
* "link3_i" on a hinge at B_i (beta_i - theta_i, relative): a uniform rod of l3, 0.13 kg;
* the platform "platform": slide x, slide y, hinge z (x, y, alpha), 0.25 kg, I_zz = 0.002;
* the loops are closed by ``<equality><connect site1 site2/>``: the end of link3_i
  (site "c3_i") coincides with the platform's point h e(gamma_i + pi/2) (site "cp_i").

No gravity, contacts disabled, zero armature and damping.  Motors: the three hinges at
A_i and the active sliders, gear 1 (N m, N), no control limits; the disturbance wrench
acts through ``xfrc_applied`` of the platform (at its centre of mass = its centre).

``mujoco`` (PyPI, pinned in requirements-bench.txt) is a benchmark-only dependency.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

def _f(x: float) -> str:
    return repr(float(x))


def mjcf_xml(
    robot: Any, *, timestep: float = 0.002, integrator: str = "Euler",
    solref: tuple[float, float] | None = None, solimp: tuple[float, ...] | None = None,
    tolerance: float | None = None, iterations: int | None = None,
) -> str:
    """The MJCF text of ``robot`` (a :class:`pkm_sim.RobotDescription`).

    ``timestep`` (s) and ``integrator`` ("Euler", "implicitfast", "RK4") of ``<option>``;
    ``solref`` / ``solimp`` of the loop-closing equality constraints (None: MuJoCo's
    defaults; negative solref values are MuJoCo's direct stiffness/damping form);
    ``tolerance`` / ``iterations`` of the constraint solver (None: defaults).
    """
    r = robot
    opt = [f'timestep="{_f(timestep)}"', f'integrator="{integrator}"', 'gravity="0 0 0"']
    if tolerance is not None:
        opt.append(f'tolerance="{_f(tolerance)}"')
    if iterations is not None:
        opt.append(f'iterations="{int(iterations)}"')
    eq_attr = ""
    if solref is not None:
        eq_attr += f' solref="{_f(solref[0])} {_f(solref[1])}"'
    if solimp is not None:
        eq_attr += ' solimp="' + " ".join(_f(v) for v in solimp) + '"'
    tiny = 1e-9  # inertia about axes that never rotate (planar motion); must be > 0 in MJCF
    lines = [
        '<mujoco model="%s">' % r.name,
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option {" ".join(opt)}>',
        '    <flag contact="disable" gravity="disable"/>',
        '  </option>',
        '  <worldbody>',
    ]
    for i in range(3):
        g = float(r.gamma[i])
        ax, ay = r.a * math.cos(g + 0.5 * math.pi), r.a * math.sin(g + 0.5 * math.pi)
        i2 = r.m2 * r.l2**2 / 12.0
        i3 = r.m3 * r.l3**2 / 12.0
        lines += [
            f'    <body name="slider_{i + 1}" pos="{_f(ax)} {_f(ay)} 0">',
            f'      <inertial pos="0 0 0" mass="{_f(r.m1)}" diaginertia="{tiny} {tiny} {tiny}"/>',
        ]
        if r.prismatic_active[i]:
            lines.append(f'      <joint name="zeta_{i + 1}" type="slide" axis="{_f(math.cos(g))} {_f(math.sin(g))} 0"/>')
        lines += [
            f'      <body name="link2_{i + 1}" pos="0 0 0">',
            f'        <joint name="theta_{i + 1}" type="hinge" axis="0 0 1"/>',
            f'        <inertial pos="{_f(r.l2 / 2)} 0 0" mass="{_f(r.m2)}" diaginertia="{tiny} {_f(i2)} {_f(i2)}"/>',
            f'        <body name="link3_{i + 1}" pos="{_f(r.l2)} 0 0">',
            f'          <joint name="beta_{i + 1}" type="hinge" axis="0 0 1"/>',
            f'          <inertial pos="{_f(r.l3 / 2)} 0 0" mass="{_f(r.m3)}" diaginertia="{tiny} {_f(i3)} {_f(i3)}"/>',
            f'          <site name="c3_{i + 1}" pos="{_f(r.l3)} 0 0"/>',
            '        </body>',
            '      </body>',
            '    </body>',
        ]
    lines += [
        '    <body name="platform" pos="0 0 0">',
        '      <joint name="x" type="slide" axis="1 0 0"/>',
        '      <joint name="y" type="slide" axis="0 1 0"/>',
        '      <joint name="alpha" type="hinge" axis="0 0 1"/>',
        f'      <inertial pos="0 0 0" mass="{_f(r.mn)}" diaginertia="{_f(r.In / 2)} {_f(r.In / 2)} {_f(r.In)}"/>',
    ]
    for i in range(3):
        g = float(r.gamma[i]) + 0.5 * math.pi
        lines.append(f'      <site name="cp_{i + 1}" pos="{_f(r.h * math.cos(g))} {_f(r.h * math.sin(g))} 0"/>')
    lines += ['    </body>', '  </worldbody>', '  <equality>']
    for i in range(3):
        lines.append(f'    <connect name="loop_{i + 1}" site1="c3_{i + 1}" site2="cp_{i + 1}"{eq_attr}/>')
    lines += ['  </equality>', '  <actuator>']
    for i in range(3):
        lines.append(f'    <motor name="tau_theta_{i + 1}" joint="theta_{i + 1}" gear="1"/>')
    for i in range(3):
        if r.prismatic_active[i]:
            lines.append(f'    <motor name="f_zeta_{i + 1}" joint="zeta_{i + 1}" gear="1"/>')
    lines += ['  </actuator>', '</mujoco>']
    return "\n".join(lines) + "\n"


class MujocoPkm:
    """A compiled MuJoCo model of ``robot`` with the maps to and from pkm_sim's q (eq. 14).

    ``options`` go to :func:`mjcf_xml`.  ``set_state(q, qd)`` writes a state in our
    coordinates; ``q()`` / ``qd()`` read it back; ``set_effort(effort, wrench)`` applies
    actuator efforts (eq. 8 order; locked zeta entries ignored) and the platform wrench.
    """

    def __init__(self, robot: Any, **options: Any):
        import mujoco

        self.mujoco = mujoco
        self.robot = robot
        self.xml = mjcf_xml(robot, **options)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self._zeta = [int(m.jnt_qposadr[jid(f"zeta_{i + 1}")]) if robot.prismatic_active[i] else -1 for i in range(3)]
        self._theta = [int(m.jnt_qposadr[jid(f"theta_{i + 1}")]) for i in range(3)]
        self._beta = [int(m.jnt_qposadr[jid(f"beta_{i + 1}")]) for i in range(3)]
        #: qpos addresses of the platform's x, y, alpha (a timed loop reads ``data.qpos[pose_adr]``)
        self.pose_adr = [int(m.jnt_qposadr[jid(n)]) for n in ("x", "y", "alpha")]
        self._platform = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "platform")
        # actuator order of eq. 8 -> ctrl index (-1 for a locked slider)
        act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"tau_theta_{i + 1}") for i in range(3)]
        act += [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"f_zeta_{i + 1}") if robot.prismatic_active[i] else -1
                for i in range(3)]
        self._act = np.array(act)
        self._act_used = np.flatnonzero(self._act >= 0)
        self._act_ctrl = self._act[self._act_used]

    def set_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Write pkm_sim's (q, qd) (eq. 14 order) into qpos/qvel (beta relative to theta)."""
        d = self.data
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        for i in range(3):
            if self._zeta[i] >= 0:
                d.qpos[self._zeta[i]] = q[3 * i]
                d.qvel[self._zeta[i]] = qd[3 * i]
            d.qpos[self._theta[i]] = q[3 * i + 1]
            d.qvel[self._theta[i]] = qd[3 * i + 1]
            d.qpos[self._beta[i]] = q[3 * i + 2] - q[3 * i + 1]
            d.qvel[self._beta[i]] = qd[3 * i + 2] - qd[3 * i + 1]
        for j in range(3):
            d.qpos[self.pose_adr[j]] = q[9 + j]
            d.qvel[self.pose_adr[j]] = qd[9 + j]
        d.time = 0.0
        self.mujoco.mj_forward(self.model, d)

    def q(self) -> np.ndarray:
        """pkm_sim's q (12,) from qpos."""
        d, q = self.data, np.zeros(12)
        for i in range(3):
            q[3 * i] = d.qpos[self._zeta[i]] if self._zeta[i] >= 0 else 0.0
            q[3 * i + 1] = d.qpos[self._theta[i]]
            q[3 * i + 2] = d.qpos[self._beta[i]] + d.qpos[self._theta[i]]
        q[9:] = d.qpos[self.pose_adr]
        return q

    def pose(self) -> np.ndarray:
        """[x, y, alpha] (m, m, rad)."""
        return self.data.qpos[self.pose_adr].copy()

    def set_effort(self, effort: np.ndarray, wrench: np.ndarray | None = None) -> None:
        """Actuator efforts (6,) in eq. 8 order (N m, N) and the platform wrench (N, N, N m)."""
        self.data.ctrl[self._act_ctrl] = np.asarray(effort)[self._act_used]
        if wrench is not None:
            self.data.xfrc_applied[self._platform, 0:2] = wrench[0:2]
            self.data.xfrc_applied[self._platform, 5] = wrench[2]

    def loop_residual(self) -> float:
        """max |C_i(link3) - C_i(platform)| (m): how far the soft loop constraints are open."""
        m, d = self.model, self.data
        res = 0.0
        for i in range(3):
            a = d.site_xpos[self.mujoco.mj_name2id(m, self.mujoco.mjtObj.mjOBJ_SITE, f"c3_{i + 1}")]
            b = d.site_xpos[self.mujoco.mj_name2id(m, self.mujoco.mjtObj.mjOBJ_SITE, f"cp_{i + 1}")]
            res = max(res, float(np.abs(a - b).max()))
        return res
