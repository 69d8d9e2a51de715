"""The tf frames of pkm_sim.frames against the kinematics: the platform frame is the FK pose,
each link frame's x-axis runs along its link to the next joint (link3 + l3 x = C_i, the
platform point from the pose), carriages ride their rails."""
from __future__ import annotations

import math

import numpy as np
import pytest

import pkm_sim
from pkm_sim import frames
from pkm_sim import kinematics as kin
from pkm_sim.robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX

ROBOTS = pkm_sim.robot_names()
POSES = [np.array([0.150, 0.000, math.radians(25.0)]), np.array([-0.190, 0.020, math.radians(37.0)]),
         np.array([0.020, -0.040, math.radians(-10.0)])]


def _configurations(robot):
    """(pose from FK of the actuators, q) for a few poses and slider positions within the stroke."""
    out = []
    for k, pose in enumerate(POSES):
        zeta = np.where(robot.prismatic_active, [0.03, -0.05, 0.01][k % 3] * np.array([1.0, -0.5, 0.7]), 0.0)
        theta, beta = kin.inverse_kinematics(robot, pose, zeta)
        fk = kin.forward_kinematics(robot, theta, zeta, pose + np.array([0.003, -0.002, 0.01]))
        q = np.zeros(12)
        q[ZETA_IDX], q[THETA_IDX], q[BETA_IDX], q[POSE_IDX] = zeta, theta, beta, fk
        out.append((fk, q))
    return out


def _x_axis(yaw):
    return np.array([math.cos(yaw), math.sin(yaw)])


@pytest.mark.parametrize("name", ROBOTS)
def test_dynamic_frames_follow_the_kinematics(name):
    robot = pkm_sim.load_robot(name)
    for fk, q in _configurations(robot):
        f = frames.dynamic_frames(robot, q)
        assert f.names == frames.DYNAMIC_FRAMES and f.xy.shape == (10, 2) and f.yaw.shape == (10,)
        at = dict(zip(f.names, zip(f.xy, f.yaw)))
        xy, yaw = at["platform"]
        np.testing.assert_array_equal(xy, fk[:2])
        assert yaw == fk[2]
        # the platform joints from the pose (eq. 6 corrected), independent of the chain frames
        C = kin.platform_points(robot, fk)
        for i in range(3):
            n = i + 1
            rail = robot.base_point(i)
            c_xy, c_yaw = at[f"carriage_{n}"]
            np.testing.assert_allclose(c_xy, rail + q[ZETA_IDX][i] * _x_axis(robot.gamma[i]), atol=1e-15)
            assert c_yaw == robot.gamma[i]
            l2_xy, l2_yaw = at[f"link2_{n}"]
            np.testing.assert_array_equal(l2_xy, c_xy)
            l3_xy, l3_yaw = at[f"link3_{n}"]
            np.testing.assert_allclose(l2_xy + robot.l2 * _x_axis(l2_yaw), l3_xy, atol=1e-15)
            np.testing.assert_allclose(l3_xy + robot.l3 * _x_axis(l3_yaw), C[i], atol=1e-10)
            assert (l2_yaw, l3_yaw) == (q[THETA_IDX][i], q[BETA_IDX][i])


@pytest.mark.parametrize("name", ROBOTS)
def test_static_frames_are_the_rail_middles(name):
    robot = pkm_sim.load_robot(name)
    f = frames.static_frames(robot)
    assert f.names == ("rail_1", "rail_2", "rail_3") == frames.STATIC_FRAMES
    for i in range(3):
        g = robot.gamma[i]
        np.testing.assert_allclose(f.xy[i], robot.a * np.array([math.cos(g + math.pi / 2), math.sin(g + math.pi / 2)]),
                                   atol=1e-15)
        assert f.yaw[i] == g
