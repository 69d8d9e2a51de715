"""Send the planner one goal on pkm/move_to, print its feedback and its result: commanding the
robot from rclpy code of your own (docs/ros.md, "Commanding the robot").

    pkm launch goals_3prrr &                       # or: ros2 launch redundant_pkm pkm.launch.py scenario:=goals_3prrr
    python examples/move_to_client.py 0.05 0.02 0.5          # x (m), y (m), alpha (rad)
    python examples/move_to_client.py 0.05 0.02 0.5 --ros-args -r __ns:=/r1   # the robot of namespace r1

Exit status 0 when the goal succeeded, 1 otherwise (a rejection's reason is on /diagnostics).
"""
import math
import sys

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionClient

from pkm_msgs.action import MoveTo


def main() -> int:
    rclpy.init(args=sys.argv)
    x, y, alpha = (float(v) for v in rclpy.utilities.remove_ros_args(sys.argv)[1:4])
    node = rclpy.create_node("move_to_client")
    client = ActionClient(node, MoveTo, "pkm/move_to")  # relative: in the node's namespace
    if not client.wait_for_server(timeout_sec=10.0):
        print("pkm/move_to is not available: is the node set running?")
        return 1
    pose = PoseStamped()  # in the planner's frame (frame_id "" is that frame); stamp 0: start at once
    pose.pose.position.x, pose.pose.position.y = x, y
    pose.pose.orientation.z, pose.pose.orientation.w = math.sin(alpha / 2.0), math.cos(alpha / 2.0)
    goal = MoveTo.Goal(poses=[pose], label="example")

    def feedback(msg):
        p = msg.feedback.progress
        print(f"progress {p.progress:4.0%}  error {p.position_error * 1e3:.2f} mm  margin {p.type2_margin:.3f}")

    sent = client.send_goal_async(goal, feedback_callback=feedback)
    rclpy.spin_until_future_complete(node, sent)
    handle = sent.result()
    if not handle.accepted:
        print("rejected: the planner's /diagnostics and log say why")
        return 1
    done = handle.get_result_async()
    rclpy.spin_until_future_complete(node, done)
    result = done.result().result
    print(f"{'succeeded' if result.success else 'aborted'}: {result.message}")
    node.destroy_node()
    rclpy.shutdown()
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
