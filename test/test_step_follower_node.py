"""step_follower_node, the stub's simulated diff-drive base and persons seen from the robot, in
process: cmd_vel as Twist or TwistStamped from robot_pose or odom, arrivals, stops (stale pose,
bad input, deactivate, shutdown, Ctrl-C), the policy, stub and follower driving the base to the
goal without stopping at the waypoints, and detections in base_link placed in the map."""

import math
import signal
import subprocess
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from rlslm_ros.ros import conversions as conv
from rlslm_ros.testing.ros_testing import PYTHON, InProcess, node_cmd, random_domain, ros_env, wait_until

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
MAX_V, MAX_W = 0.5, 1.5
STEP_M = 0.45
EPS = 1e-9
SIGINT_WAIT_S = 20.0


def follower(context, *overrides, managed=False):
    from rclpy.parameter import Parameter

    from rlslm_ros.nodes.step_follower_node import StepFollowerLifecycleNode, StepFollowerNode

    params = [Parameter(k, value=v) for k, v in (("max_linear_mps", MAX_V), ("max_angular_rps", MAX_W), *overrides)]
    kind = StepFollowerLifecycleNode if managed else StepFollowerNode
    return kind(context=context, parameter_overrides=params)


def linear(msg):
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    return twist.linear.x, twist.linear.y, twist.angular.z


def test_follower_drives_toward_the_step_goal_announces_it_and_skips_bad_input(context):
    node = follower(context, ("step_timeout_s", 30.0))
    rig = InProcess(context, node)
    cmds = rig.collect(Twist, "cmd_vel")
    arrivals = rig.collect(PoseStamped, "step_arrival")
    robot_pub = rig.publisher(PoseStamped, "robot_pose")
    goal_pub = rig.publisher(PoseStamped, "step_goal")
    pose = [1.0, 1.0, 0.0]

    def feed(done):
        robot_pub.publish(conv.pose_to_stamped(*pose, "map"))
        return done()

    try:
        assert not rig.spin(lambda: cmds, 0.5)  # idle: nothing on cmd_vel
        goal_pub.publish(conv.pose_to_stamped(3.0, 1.0, 0.0, "map"))
        assert rig.spin(lambda: feed(lambda: len(cmds) > 10 and linear(cmds[-1])[0] > 0.3), 5.0)
        # bad input is skipped with a reason; the command stays finite and within the limits
        goal_pub.publish(conv.pose_to_stamped(-3.0, 1.0, 0.0, "odom"))
        bad = conv.pose_to_stamped(1.0, 1.0, 0.0, "map")
        bad.pose.position.x = math.nan
        robot_pub.publish(bad)
        assert rig.spin(lambda: rig.warned("step_goal skipped: frame 'odom' is not 'map'")
                        and rig.warned("robot_pose skipped: pose has a NaN or inf coordinate"), 5.0)
        pose[0] = 2.92  # close: the arrival goes out
        assert rig.spin(lambda: feed(lambda: arrivals), 5.0)
        assert conv.pose_from_stamped(arrivals[0], "map").value[:2] == pytest.approx((3.0, 1.0))
        values = np.array([linear(m) for m in cmds])
        assert np.all(np.isfinite(values)) and np.all(np.abs(values[:, 0]) <= MAX_V + EPS)
        assert np.all(np.abs(values[:, 2]) <= MAX_W + EPS) and np.all(values[:, 1] == 0.0)
        # the pose goes stale: zero twists
        assert rig.spin(lambda: linear(cmds[-1]) == (0.0, 0.0, 0.0), 5.0)
        assert rig.warned("older than pose_timeout_s")
        # a step goal 100 m away is refused: the base brakes to a stop
        robot_pub.publish(conv.pose_to_stamped(2.6, 1.0, 0.0, "map"))
        goal_pub.publish(conv.pose_to_stamped(102.0, 1.0, 0.0, "map"))
        assert rig.spin(lambda: rig.warned("farther than max_step_distance_m"), 5.0)
        # destroying the node (shutdown) sends one zero twist first
        count = len(cmds)
        node._stop()
        assert rig.spin(lambda: len(cmds) > count, 2.0) and linear(cmds[-1]) == (0.0, 0.0, 0.0)
    finally:
        rig.close()


def test_follower_stamped_from_odometry_and_holonomic(context):
    node = follower(context, ("stamped", True), ("pose_source", "odom"), ("robot_model", "holonomic"),
                    ("robot_frame", "base_footprint"))
    rig = InProcess(context, node)
    cmds = rig.collect(TwistStamped, "cmd_vel")
    odom_pub = rig.publisher(Odometry, "odom")
    goal_pub = rig.publisher(PoseStamped, "step_goal")
    try:
        # an odometry in odom (no TF) is skipped; the localisation's map-frame odometry is used
        odom_pub.publish(conv.odometry_to_msg(0.0, 0.0, 0.0, 0.0, 0.0, "odom", "base_link"))
        assert rig.spin(lambda: rig.warned("odom skipped: frame 'odom' is not 'map'"), 5.0)
        def feed():
            odom_pub.publish(conv.odometry_to_msg(0.0, 0.0, math.pi / 2, 0.0, 0.0, "map", "base_link"))
            return len(cmds) > 15

        feed()
        goal_pub.publish(conv.pose_to_stamped(-2.0, 0.0, math.pi / 2, "map"))
        assert rig.spin(feed, 5.0)
        last = cmds[-1]
        assert last.header.frame_id == "base_footprint"
        vx, vy, wz = linear(last)
        assert vy > 0.3 and abs(vx) < 1e-6 and abs(wz) < 1e-6  # sideways, straight at the goal
    finally:
        rig.close()


def test_managed_follower_publishes_only_while_active_and_stops_on_deactivate(context):
    node = follower(context, managed=True)
    rig = InProcess(context, node)
    cmds = rig.collect(Twist, "cmd_vel")
    robot_pub = rig.publisher(PoseStamped, "robot_pose")
    goal_pub = rig.publisher(PoseStamped, "step_goal")

    def feed():
        robot_pub.publish(conv.pose_to_stamped(0.0, 0.0, 0.0, "map"))
        return False

    try:
        # read-only parameters are settable while unconfigured (re-read at configure)
        from rclpy.parameter import Parameter

        assert node.set_parameters([Parameter("stamped", value=False)])[0].successful
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        refused = node.set_parameters([Parameter("pose_source", value="odom")])[0]
        assert not refused.successful and "read-only while the node is configured" in refused.reason
        goal_pub.publish(conv.pose_to_stamped(2.0, 0.0, 0.0, "map"))
        rig.spin(feed, 0.5)
        assert cmds == []  # inactive: nothing
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        goal_pub.publish(conv.pose_to_stamped(2.0, 0.0, 0.0, "map"))
        assert rig.spin(lambda: feed() or (cmds and linear(cmds[-1])[0] > 0.2), 5.0)
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        rig.spin(timeout_s=0.3)
        count = len(cmds)
        assert linear(cmds[-1]) == (0.0, 0.0, 0.0)  # the last command before deactivating: a stop
        rig.spin(feed, 0.5)
        assert len(cmds) == count  # nothing while inactive
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert node.set_parameters([Parameter("pose_source", value="odom")])[0].successful
    finally:
        rig.close()


def test_ctrl_c_sends_a_zero_twist_before_the_node_exits(tmp_path):
    """The context stays up through SIGINT, so the last cmd_vel is a stop."""
    from rlslm_ros.testing.ros_testing import Listener

    domain = random_domain()
    listener = Listener(domain)
    cmds = listener.subscribe(Twist, "/cmd_vel")
    node = listener.node
    robot_pub = node.create_publisher(PoseStamped, "robot_pose", 10)
    goal_pub = node.create_publisher(PoseStamped, "step_goal", 10)
    proc = subprocess.Popen([PYTHON, *node_cmd("step_follower_node", "step_timeout_s:=60.0")], env=ros_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        def moving():
            robot_pub.publish(conv.pose_to_stamped(0.0, 0.0, 0.0, "map"))
            goal_pub.publish(conv.pose_to_stamped(3.0, 0.0, 0.0, "map"))
            msgs = listener.messages(cmds)
            return bool(msgs) and msgs[-1].linear.x > 0.1

        assert wait_until(moving, SIGINT_WAIT_S, 0.05)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=SIGINT_WAIT_S)
        assert proc.returncode == 0, out
        assert "Traceback" not in out
        assert wait_until(lambda: listener.messages(cmds)[-1].linear.x == 0.0, 5.0), out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        listener.close()


def test_stub_diff_drive_base_moves_only_on_cmd_vel_and_publishes_odom(context):
    from rclpy.parameter import Parameter

    from rlslm_ros.nodes.perception_stub_node import PerceptionStubNode

    stub = PerceptionStubNode(context=context, parameter_overrides=[
        Parameter("simulate_robot", value=True), Parameter("robot_model", value="diff_drive"),
        Parameter("rate_hz", value=50.0), Parameter("cmd_timeout_s", value=0.3)])
    rig = InProcess(context, stub)
    poses = rig.collect(PoseStamped, "robot_pose")
    odoms = rig.collect(Odometry, "odom")
    cmd_pub = rig.publisher(Twist, "cmd_vel")
    step_pub = rig.publisher(PoseStamped, "step_goal")
    try:
        assert rig.spin(lambda: len(poses) > 5 and odoms, 5.0)
        start = conv.pose_from_stamped(poses[-1], "map").value
        assert start[:2] == pytest.approx((2.0, 3.0))  # the bundled scenario's start
        step_pub.publish(conv.pose_to_stamped(5.0, 5.0, 0.0, "map"))  # a step goal does not move this base
        rig.spin(timeout_s=0.3)
        assert conv.pose_from_stamped(poses[-1], "map").value[:2] == pytest.approx(start[:2])
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            cmd_pub.publish(conv.twist_to_msg(0.4, 0.0, 0.0))
            rig.spin(timeout_s=0.05)
        moved = conv.pose_from_stamped(poses[-1], "map").value
        dist = math.dist(moved[:2], start[:2])
        assert dist == pytest.approx(0.4, abs=0.08)
        assert math.atan2(moved[1] - start[1], moved[0] - start[0]) == pytest.approx(start[2], abs=1e-6)
        assert odoms[-1].header.frame_id == "map" and odoms[-1].child_frame_id == "base_link"
        assert conv.pose_from_odometry(odoms[-1], "map").ok
        rig.spin(timeout_s=0.6)  # no command: the watchdog stops the base
        here = conv.pose_from_stamped(poses[-1], "map").value
        rig.spin(timeout_s=0.3)
        assert conv.pose_from_stamped(poses[-1], "map").value == pytest.approx(here)
        assert odoms[-1].twist.twist.linear.x == 0.0
    finally:
        rig.close()


@pytest.mark.slow
def test_policy_stub_and_follower_drive_the_base_to_the_goal_without_stopping_at_the_waypoints(context):
    from rclpy.parameter import Parameter

    from rlslm_ros.nodes.perception_stub_node import PerceptionStubNode
    from rlslm_ros.nodes.policy_node import PolicyNode

    stub = PerceptionStubNode(context=context, parameter_overrides=[
        Parameter("simulate_robot", value=True), Parameter("robot_model", value="diff_drive"),
        Parameter("publish_goal", value=True), Parameter("rate_hz", value=20.0)])
    policy = PolicyNode(context=context, parameter_overrides=[Parameter("model_path", value="")])
    rig = InProcess(context, stub, policy, follower(context))
    cmds = rig.collect(Twist, "cmd_vel")
    status = rig.collect(String, "policy_status", LATCHED)
    poses = rig.collect(PoseStamped, "robot_pose")
    steps = rig.collect(PoseStamped, "step_goal")
    try:
        assert rig.spin(lambda: status and status[-1].data == "goal_reached", 90.0), [s.data for s in status]
        values = np.array([linear(m) for m in cmds])
        assert np.all(np.abs(values[:, 0]) <= MAX_V + EPS) and np.all(np.abs(values[:, 2]) <= MAX_W + EPS)
        moving = np.flatnonzero(values[:, 0] > 0.01)
        # after the first second and before the last, it cruises: no stop at a waypoint. Braking to
        # a stop at each of the 25+ waypoints and speeding up again would keep about half of these
        # commands below half speed; a stalled test process (a robot pose late by more than
        # pose_timeout_s under load) may zero one or two
        cruise = values[moving[0] + 20:moving[-1] - 20, 0]
        slow = np.flatnonzero(cruise <= 0.5 * MAX_V)
        assert len(cruise) > 100 and len(slow) <= 0.02 * len(cruise), (len(cruise), slow)
        xy = np.array([conv.pose_from_stamped(m, "map").value[:2] for m in poses])
        assert math.dist(xy[-1], (12.0, 13.0)) <= 0.1
        assert len(steps) >= 25
    finally:
        rig.close()


def test_persons_seen_from_the_robot_are_placed_in_the_map_with_the_pose_at_their_stamp(context):
    from rclpy.parameter import Parameter

    from rlslm_ros.nodes.policy_node import PolicyNode

    node = PolicyNode(context=context, parameter_overrides=[Parameter("model_path", value=""),
                                                            Parameter("track_confirm_hits", value=1)])
    rig = InProcess(context, node)
    persons_pub = rig.publisher(PoseArray, "persons")
    robot_pub = rig.publisher(PoseStamped, "robot_pose")
    t0 = 1_000.0
    try:
        # no robot pose yet: the detections have no place, skipped with the reason
        persons_pub.publish(conv.persons_to_pose_array([[1.0, 0.0, 0.0]], "base_link", conv.time_to_msg(t0)))
        assert rig.spin(lambda: rig.warned("persons in 'base_link' skipped: no robot_pose received yet"), 5.0)
        # the robot drives along +x at 1 m/s facing +y; poses at t0 and t0 + 0.2 s
        for count, (x, t) in enumerate(((5.0, t0), (5.2, t0 + 0.2)), 1):  # each until it arrived
            def sent(x=x, t=t, count=count):
                robot_pub.publish(conv.pose_to_stamped(x, 5.0, math.pi / 2, "map", conv.time_to_msg(t)))
                return len(node.robot_poses) == count

            assert rig.spin(sent, 5.0)
        # a person 1 m ahead of the robot (its +x, the map's +y), seen at t0 + 0.1 s
        persons_pub.publish(conv.persons_to_pose_array([[1.0, 0.0, 0.3]], "base_link", conv.time_to_msg(t0 + 0.1)))
        assert rig.spin(lambda: node.people.has_frames, 5.0)
        tracked = node.people.persons_at(time.monotonic())
        assert tracked[0, :2] == pytest.approx((5.1, 6.0), abs=1e-6)
        assert tracked[0, 2] == pytest.approx(math.pi / 2 + 0.3)  # facing 0.3 rad left of the robot's heading
        # any other frame is still skipped; a stamp far from every pose too
        # (one at a time: the node reads persons keep-last 1)
        persons_pub.publish(conv.persons_to_pose_array([[1.0, 0.0, 0.0]], "odom", conv.time_to_msg(t0 + 0.1)))
        assert rig.spin(lambda: rig.warned("frame 'odom' is not 'map' nor the robot frame 'base_link'"), 5.0)
        persons_pub.publish(conv.persons_to_pose_array([[1.0, 0.0, 0.0]], "base_link", conv.time_to_msg(t0 + 5.0)))
        assert rig.spin(lambda: rig.warned("no robot_pose within robot_frame_max_gap_s 0.25 s"), 5.0)
    finally:
        rig.close()
