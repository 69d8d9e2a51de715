"""The hand-written CDR of pkm_ros.cdr against rosidl's own (de)serializer (the truth)."""
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from geometry_msgs.msg import PoseStamped
from pkm_msgs.msg import ActuatorSetpoints, ControllerState, KinematicState
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from pkm_ros import cdr

RNG = np.random.default_rng(4)


@pytest.mark.parametrize("frame", ["", "w", "world", "base_link_x"])
@pytest.mark.parametrize("names,n", [(["zeta_1", "theta_1", "beta_1", "zeta_2", "theta_2", "beta_2", "zeta_3",
                                       "theta_3", "beta_3"], 9), (["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2",
                                                                    "zeta_3"], 6), (["a"], 1), ([], 0)])
def test_joint_state_round_trips_through_rosidl(frame, names, n):
    pos, vel, eff = RNG.normal(size=n), RNG.normal(size=n), RNG.normal(size=n if n != 6 else 0)
    ns = 1_234_567_891_234
    m = deserialize_message(cdr.encode_joint_state(ns, names, pos, vel, eff, frame), JointState)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1234, 567_891_234)
    assert m.header.frame_id == frame and list(m.name) == names
    np.testing.assert_array_equal(np.array(m.position), pos)
    np.testing.assert_array_equal(np.array(m.velocity), vel)
    np.testing.assert_array_equal(np.array(m.effort), eff)
    # and back: our decoder reads what rosidl serialized
    s, nm, p2, v2, e2 = cdr.decode_joint_state(serialize_message(m))
    assert s == ns and nm == names
    np.testing.assert_array_equal(p2, pos)
    np.testing.assert_array_equal(v2, vel)
    np.testing.assert_array_equal(e2, eff)
    assert cdr.stamp_of(serialize_message(m)) == ns


def test_clock_and_pose():
    m = deserialize_message(cdr.encode_clock(5_000_000_123), Clock)
    assert (m.clock.sec, m.clock.nanosec) == (5, 123)
    assert cdr.decode_clock_ns(serialize_message(m)) == 5_000_000_123
    p = deserialize_message(cdr.encode_pose_stamped(7, "world", 0.1, -0.2, 0.7), PoseStamped)
    assert p.header.frame_id == "world" and p.header.stamp.nanosec == 7
    assert (p.pose.position.x, p.pose.position.y, p.pose.position.z) == (0.1, -0.2, 0.0)
    q = p.pose.orientation
    assert (q.x, q.y) == (0.0, 0.0) and q.z == pytest.approx(math.sin(0.35)) and q.w == pytest.approx(math.cos(0.35))


@pytest.mark.parametrize("parent,children", [("world", ("carriage_1", "link2_1", "ab", "platform")),
                                             ("w", ("rail_1", "rail_2", "rail_3")), ("", ("x",)), ("world", ())])
def test_tf_message_round_trips_through_rosidl(parent, children):
    enc = cdr.TfMessageEncoder(parent, children)
    xy, yaw = RNG.normal(size=(len(children), 2)), RNG.uniform(-4.0, 4.0, size=len(children))
    for ns in (0, 3_000_000_017, 1_234_567_891_234):
        b = enc.encode(ns, xy.tolist(), yaw.tolist())
        m = deserialize_message(b, TFMessage)
        assert len(m.transforms) == len(children)
        for t, child, (x, y), a in zip(m.transforms, children, xy, yaw):
            assert (t.header.stamp.sec, t.header.stamp.nanosec) == divmod(ns, 10**9)
            assert (t.header.frame_id, t.child_frame_id) == (parent, child)
            v, r = t.transform.translation, t.transform.rotation
            assert (v.x, v.y, v.z) == (x, y, 0.0)
            # the quaternion turns the x-axis by yaw about z (v' = q v q*, written out)
            turned = (1 - 2 * (r.y ** 2 + r.z ** 2), 2 * (r.x * r.y + r.w * r.z), 2 * (r.x * r.z - r.w * r.y))
            np.testing.assert_allclose(turned, (math.cos(a), math.sin(a), 0.0), atol=1e-15)
            assert r.x ** 2 + r.y ** 2 + r.z ** 2 + r.w ** 2 == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("status", [0, 1])
def test_actuator_setpoints(status):
    names = ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    a6 = [RNG.normal(size=6) for _ in range(3)]
    a12 = [RNG.normal(size=12) for _ in range(3)]
    b = cdr.encode_actuator_setpoints(42, status, names, *a6, *a12)
    m = deserialize_message(b, ActuatorSetpoints)
    assert m.status == status and list(m.name) == names and m.header.stamp.nanosec == 42
    for got, want in zip((m.position, m.velocity, m.acceleration, m.q, m.qd, m.qdd), (*a6, *a12)):
        np.testing.assert_array_equal(np.array(got), want)
    out = cdr.decode_actuator_setpoints(serialize_message(m))
    assert out[0] == 42 and out[1] == status and out[2] == names
    for got, want in zip(out[3:], (*a6, *a12)):
        np.testing.assert_array_equal(got, want)
    # empty q (no feed-forward data)
    out = cdr.decode_actuator_setpoints(cdr.encode_actuator_setpoints(1, 0, names, *a6, [], [], []))
    assert out[6].size == 0


@pytest.mark.parametrize("sv", [[3.0, 2.0, 1.0], []])
def test_kinematic_state(sv):
    b = cdr.encode_kinematic_state(9, "world", -1.25, 1.25, "det", 0.3, sv, 2, 0.05, 0.04, 1e-15, 2e-16,
                                   [0.1, -0.2, 0.0])
    m = deserialize_message(b, KinematicState)
    assert (m.det_a_normalized, m.type2_margin, m.type2_measure, m.type1_indicator) == (-1.25, 1.25, "det", 0.3)
    assert list(m.singular_values_j) == sv and m.classification == 2
    assert (m.type2_threshold, m.type1_threshold, m.constraint_residual, m.velocity_residual) == (0.05, 0.04, 1e-15, 2e-16)
    assert list(m.zeta) == [0.1, -0.2, 0.0] and m.header.frame_id == "world"


def test_controller_state():
    names = ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    arrays = [RNG.normal(size=6) for _ in range(8)]
    sat = [True, False, False, True, False, True]
    m = deserialize_message(cdr.encode_controller_state(11, 10, 1, names, arrays, sat, False), ControllerState)
    assert m.header.stamp.nanosec == 11 and m.setpoint_stamp.nanosec == 10 and m.setpoint_status == 1
    fields = (m.setpoint, m.measured, m.error, m.p_term, m.i_term, m.d_term, m.feedforward, m.output)
    for got, want in zip(fields, arrays):
        np.testing.assert_array_equal(np.array(got), want)
    assert list(m.saturated) == sat and m.feedforward_ok is False


def test_bad_bytes_are_refused():
    with pytest.raises(cdr.CdrError):
        cdr.decode_joint_state(b"\x00\x00\x00\x00" + bytes(20))  # big endian / not ours
    with pytest.raises(cdr.CdrError):
        cdr.decode_joint_state(cdr.encode_joint_state(1, ["a"], [1.0, 2.0])[:-4])


def test_cached_layouts_still_read_every_message_right():
    """The decoders cache the layout of repeated messages: varying stamps, values, status and
    lengths must still decode exactly as rosidl serialized them."""
    names = ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    for k in range(30):
        n_p, n_e = (6, 0) if k % 3 else (0, 6)  # same total length, different split
        m = JointState(name=names, position=RNG.normal(size=n_p).tolist(), effort=RNG.normal(size=n_e).tolist())
        m.header.stamp.sec, m.header.stamp.nanosec = k, 1000 * k
        s, nm, p, v, e = cdr.decode_joint_state(serialize_message(m))
        assert s == k * 10**9 + 1000 * k and nm == names
        np.testing.assert_array_equal(p, np.array(m.position))
        np.testing.assert_array_equal(e, np.array(m.effort))
        b = cdr.encode_actuator_setpoints(k, k % 2, names, *[RNG.normal(size=6) for _ in range(3)],
                                          *[RNG.normal(size=12 if k % 5 else 0) for _ in range(3)])
        ref = deserialize_message(b, ActuatorSetpoints)
        out = cdr.decode_actuator_setpoints(b)
        assert out[0] == k and out[1] == ref.status == k % 2
        for got, want in zip(out[3:], (ref.position, ref.velocity, ref.acceleration, ref.q, ref.qd, ref.qdd)):
            np.testing.assert_array_equal(got, np.array(want))


def _stamp(m, ns):
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
    return m


def _same_wire(ours: bytes, ref) -> bool:
    """``ours`` holds the message ``ref``: rosidl's reader finds every field equal.  (Not the bytes:
    rosidl leaves its padding uninitialised and pads before empty sequences too.)"""
    return deserialize_message(ours, type(ref)) == ref


@pytest.mark.parametrize("frame", ["", "world", "base_link_x"])
def test_encoders_agree_with_rosidl_for_every_layout(frame):
    """Each encoder (one cached struct per layout) against rclpy's (de)serializer, with lengths and
    strings that change from one message to the next (each is a new layout)."""
    names6 = ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    for k, n in enumerate((6, 0, 3, 6, 1)):
        ns = 1_234_567_891 * (k + 1)
        a = [RNG.normal(size=n) for _ in range(9)]
        names = names6[:n]
        js = _stamp(JointState(name=names, position=a[0].tolist(), velocity=a[1][: n // 2].tolist(),
                               effort=a[2].tolist()), ns)
        js.header.frame_id = frame
        assert _same_wire(cdr.encode_joint_state(ns, names, a[0], a[1][: n // 2], a[2], frame), js)
        pose = _stamp(PoseStamped(), ns)
        pose.header.frame_id = frame
        pose.pose.position.x, pose.pose.position.y = float(a[0].sum()), -1.5
        _, _, qz, qw = cdr.yaw_quaternion(0.1 * k)
        pose.pose.orientation.z, pose.pose.orientation.w = qz, qw
        assert _same_wire(cdr.encode_pose_stamped(ns, frame, float(a[0].sum()), -1.5, 0.1 * k), pose)
        sp = _stamp(ActuatorSetpoints(status=k % 3, name=names, position=a[0].tolist(), velocity=a[1].tolist(),
                                      acceleration=a[2].tolist(), q=a[3][: n // 2].tolist(), qd=a[4].tolist(),
                                      qdd=[]), ns)
        sp.header.frame_id = frame
        assert _same_wire(cdr.encode_actuator_setpoints(ns, k % 3, names, a[0], a[1], a[2], a[3][: n // 2], a[4], [],
                                             frame), sp)
        ks = _stamp(KinematicState(det_a_normalized=-0.5 * k, type2_margin=0.25, type2_measure="det" * (k % 2),
                                   type1_indicator=0.75, singular_values_j=a[5][:3].tolist(), classification=k,
                                   type2_threshold=0.05, type1_threshold=0.04, constraint_residual=1e-15,
                                   velocity_residual=2e-16, zeta=a[6].tolist()), ns)
        ks.header.frame_id = frame
        assert _same_wire(cdr.encode_kinematic_state(ns, frame, -0.5 * k, 0.25, "det" * (k % 2), 0.75, a[5][:3], k, 0.05, 0.04,
                                          1e-15, 2e-16, a[6]), ks)
        sat = [bool(i % 2) for i in range(n)]
        arrays = [RNG.normal(size=n) for _ in range(8)]
        cs = _stamp(ControllerState(setpoint_status=k % 2, name=names, saturated=sat, feedforward_ok=bool(k % 2)), ns)
        cs.header.frame_id = frame
        cs.setpoint_stamp.sec, cs.setpoint_stamp.nanosec = divmod(ns - 5, 10**9)
        (cs.setpoint, cs.measured, cs.error, cs.p_term, cs.i_term, cs.d_term, cs.feedforward,
         cs.output) = [v.tolist() for v in arrays]
        assert _same_wire(cdr.encode_controller_state(ns, ns - 5, k % 2, names, arrays, sat, bool(k % 2),
                                           frame), cs)
