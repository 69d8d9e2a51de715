"""The mechanism as a visualization_msgs/MarkerArray for RViz (a closed chain has no URDF).

ROS message glue only: the points come from :func:`pkm_sim.kinematics.chain_points` and
:func:`pkm_sim.frames.static_frames`, the colour from :func:`pkm_ros.colours.margin_colour`.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from pkm_sim import frames
from pkm_sim import kinematics as kin
from pkm_ros.colours import margin_colour
from pkm_sim.robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX

__all__ = ["mechanism_markers"]


def _pt(xy: Sequence[float], z: float = 0.0) -> Point:
    return Point(x=float(xy[0]), y=float(xy[1]), z=z)


def mechanism_markers(robot: Any, q: np.ndarray, margin: float, wrench: np.ndarray, stamp: TimeMsg,
                      frame_id: str) -> MarkerArray:
    """The mechanism at the configuration ``q`` (12,): rails, sliders, links, joints, platform
    (coloured by the unit-free type-II ``margin``), the disturbance ``wrench`` [Fx N, Fy N, Mz N m]
    (force arrow, torque arc) and a label, in ``frame_id``."""

    def marker(mid: int, ns: str, mtype: int, scale: tuple[float, float, float], rgba: tuple) -> Marker:
        m = Marker()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns, m.id, m.type, m.action = ns, mid, mtype, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = scale
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
        return m

    pose = q[POSE_IDX]
    A, B, C = kin.chain_points(robot, pose, q[THETA_IDX], q[BETA_IDX], q[ZETA_IDX], check_stroke=False)
    col = margin_colour(margin)
    out = MarkerArray()
    rails = marker(0, "base", Marker.LINE_LIST, (0.004, 0.0, 0.0), (0.5, 0.5, 0.5, 1.0))
    half = 0.5 * robot.stroke
    rail = frames.static_frames(robot)  # each rail's middle, along gamma_i
    for i in range(3):
        e = np.array([math.cos(rail.yaw[i]), math.sin(rail.yaw[i])])
        c0 = rail.xy[i]
        s = half if robot.prismatic_active[i] else 0.01  # a locked chain: a short mark
        rails.points += [_pt(c0 - s * e), _pt(c0 + s * e)]
    out.markers.append(rails)
    sliders = marker(1, "sliders", Marker.CUBE_LIST, (0.025, 0.025, 0.01), (0.2, 0.3, 0.8, 1.0))
    sliders.points = [_pt(a) for a in A]
    out.markers.append(sliders)
    links = marker(2, "links", Marker.LINE_LIST, (0.008, 0.0, 0.0), (*col, 1.0))
    for i in range(3):
        links.points += [_pt(A[i]), _pt(B[i]), _pt(B[i]), _pt(C[i])]
    out.markers.append(links)
    joints = marker(3, "joints", Marker.SPHERE_LIST, (0.012, 0.012, 0.012), (0.1, 0.1, 0.1, 1.0))
    joints.points = [_pt(p) for p in (*A, *B, *C)]
    out.markers.append(joints)
    plat = marker(4, "platform", Marker.TRIANGLE_LIST, (1.0, 1.0, 1.0), (*col, 0.8))
    plat.points = [_pt(C[0]), _pt(C[1]), _pt(C[2])]
    out.markers.append(plat)
    w = np.asarray(wrench, dtype=float)
    centre = pose[:2]
    force = marker(5, "disturbance_force", Marker.ARROW, (0.006, 0.012, 0.012), (1.0, 0.0, 1.0, 1.0))
    fn = math.hypot(w[0], w[1])
    if fn > 0.0:
        length = 0.02 + 0.08 * min(fn / 10.0, 1.0)  # 10 N and above: 0.1 m
        force.points = [_pt(centre, 0.01), _pt(centre + length * w[:2] / fn, 0.01)]
    else:
        force.action = Marker.DELETE
    out.markers.append(force)
    torque = marker(6, "disturbance_torque", Marker.LINE_STRIP, (0.005, 0.0, 0.0), (1.0, 0.0, 1.0, 1.0))
    if w[2] != 0.0:
        span = math.copysign(min(abs(w[2]) / 0.2, 1.0) * 1.5 * math.pi, w[2])  # 0.2 N m: 270 deg
        r = 0.7 * robot.h
        angs = pose[2] + np.linspace(0.0, span, 24)
        torque.points = [_pt(centre + r * np.array([math.cos(a), math.sin(a)]), 0.01) for a in angs]
        tip = angs[-1]
        back = tip - math.copysign(0.35, span)
        for s in (0.8, 1.2):  # arrow head
            torque.points.append(_pt(centre + s * r * np.array([math.cos(back), math.sin(back)]), 0.01))
            torque.points.append(_pt(centre + r * np.array([math.cos(tip), math.sin(tip)]), 0.01))
    else:
        torque.action = Marker.DELETE
    out.markers.append(torque)
    label = marker(7, "label", Marker.TEXT_VIEW_FACING, (0.0, 0.0, 0.02), (1.0, 1.0, 1.0, 1.0))
    label.pose.position.x, label.pose.position.y, label.pose.position.z = float(centre[0]), float(centre[1]), 0.05
    label.text = f"type-II margin {margin:.3f}"
    out.markers.append(label)
    return out
