"""The three nodes as separate processes, driven by a committed bag, end to end; start-up
errors; parameters refused at runtime."""

import math
import subprocess
import time
import zipfile

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from rlslm_ros.core.resources import default_scenario_path
from rlslm_ros.core.scenario import Room, load_scenario
from rlslm_ros.ros import conversions as conv
from rlslm_ros.testing.ros_testing import (
    PYTHON,
    ROOT,
    InProcess,
    finite_pose,
    node_cmd,
    random_domain,
    ros_env,
    spin_until,
)

BAGS = ROOT / "test" / "bags"
STEP_M = 0.45
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A detector's QoS: best effort (the nodes' old reliable reader got nothing from it).
SENSOR = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
E2E_TIMEOUT_S = 60.0
STARTUP_TIMEOUT_S = 60.0


def set_param(listener, node_name, name, value):
    """Set one parameter through the node's service; return the SetParametersResult."""
    client = listener.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    assert client.wait_for_service(timeout_sec=10.0), f"{node_name} has no parameter service"
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    assert listener.wait_for(future.done, 10.0)
    return future.result().results[0]


@pytest.mark.slow
def test_suite_end_to_end_with_the_bad_messages_bag(ros):
    procs, listener = ros
    scenario = load_scenario(default_scenario_path())
    for topic, kind in (("/step_goal", PoseStamped), ("/social_plan", Path), ("/robot_pose", PoseStamped),
                        ("/persons", PoseArray)):
        listener.subscribe(kind, topic)
    listener.subscribe(String, "/policy_status", LATCHED)
    policy = procs.start("policy", node_cmd("policy_node", "model_path:=''"))
    field = procs.start("field", node_cmd("comfort_field_node", "rate_hz:=5.0"))
    stub = procs.start("stub", node_cmd("perception_stub_node", "simulate_robot:=true", "publish_persons:=false",
                                        "robot_speed_mps:=3.0", "rate_hz:=20.0"))
    # bad_messages = the default scene (one person facing across the diagonal) + a NaN pose,
    # a zero quaternion and a wrong frame at 10, 20 and 30 s bag time; played twice as fast.
    player = procs.start("play", ["-m", "rlslm_ros.cli.bag", "play", str(BAGS / "bad_messages"), "--rate", "2",
                                  "--start-delay-s", "5"])

    def reached():
        return "goal_reached" in [m.data for m in listener.messages("/policy_status")]

    assert listener.wait_for(reached, E2E_TIMEOUT_S), procs.log("policy")
    # the map came twice (the bag and the stub both latch it): the same map, prepared once
    assert procs.log("policy").count("map in use:") == 1, procs.log("policy")
    player.wait(E2E_TIMEOUT_S)
    assert player.returncode == 0, procs.log("play")
    time.sleep(1.0)
    for name, proc in (("policy", policy), ("field", field), ("stub", stub)):
        assert proc.poll() is None, f"{name} died:\n{procs.log(name)}"

    # the robot reached the goal
    robot = np.array([conv.pose_from_stamped(m, "map").value for m in listener.messages("/robot_pose")])
    assert math.dist(robot[-1, :2], scenario.goal) <= 0.1 + 1e-6
    # consecutive step goals are one step apart; only the last may be shorter (onto the goal)
    steps = np.array([conv.pose_from_stamped(m, "map").value for m in listener.messages("/step_goal")])
    gaps = np.linalg.norm(np.diff(steps[:, :2], axis=0), axis=1)
    assert len(steps) >= 20
    np.testing.assert_allclose(gaps[:-1], STEP_M, atol=0.01)
    assert gaps[-1] <= STEP_M + 0.01 and math.dist(steps[-1, :2], scenario.goal) <= 0.1
    headings = np.arctan2(np.diff(steps[:, 1]), np.diff(steps[:, 0]))
    np.testing.assert_allclose(np.cos(headings - steps[1:, 2]), 1.0, atol=1e-6)  # oriented along the step
    # the path passes behind the person, who faces across the start-goal line
    px, py, pyaw = scenario.persons_array()[0]
    closest = robot[np.argmin(np.linalg.norm(robot[:, :2] - [px, py], axis=1)), :2]
    assert np.dot(closest - [px, py], [math.cos(pyaw), math.sin(pyaw)]) < 0
    # a predicted plan came with the steps, ending at the goal
    plans = listener.messages("/social_plan")
    assert plans and conv.path_from_msg(plans[0], "map").value[-1] == pytest.approx(scenario.goal)

    # a late-joining subscriber gets the latched costmap over the map's extent (the room and its walls)
    listener.subscribe(OccupancyGrid, "/social_costmap", LATCHED, key="costmap")
    assert listener.wait_for(lambda: listener.messages("costmap"), 15.0), procs.log("field")
    grid = listener.messages("costmap")[-1]
    assert (grid.info.width, grid.info.height, grid.header.frame_id) == (312, 312, "map")
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == pytest.approx((-0.3, -0.3))
    assert grid.info.resolution == pytest.approx(0.05)
    values = conv.occupancy_to_array(grid)
    assert values.min() >= 0 and values.max() <= 100 and values.max() == 100  # saturated at the person

    # no NaN on any topic
    assert all(finite_pose(m) for m in listener.messages("/step_goal") + listener.messages("/robot_pose"))
    assert all(finite_pose(p) for plan in plans for p in plan.poses)

    # every bad message was logged and skipped by both consumers
    for name in ("policy", "field"):
        log = procs.log(name)
        assert "persons skipped: person 0 has a NaN or inf coordinate" in log, log
        assert "persons skipped: person 0: quaternion norm 0 is ~zero" in log, log
        assert "persons skipped: frame 'odom' is not 'map'" in log, log
    # before the bag played, the policy warned about missing inputs and published nothing early
    assert "no step goals: persons" in procs.log("policy")

    # a bad value at runtime is refused with a reason; a good one is taken
    refused = set_param(listener, "policy_node", "sigma", -1.0)
    assert not refused.successful and "sigma" in refused.reason
    assert set_param(listener, "policy_node", "sigma", 1.0).successful
    refused = set_param(listener, "comfort_field_node", "heading_mode", "north")
    assert not refused.successful and "heading_mode must be one of" in refused.reason
    assert set_param(listener, "comfort_field_node", "heading_mode", "robot_yaw").successful
    for name, proc in (("policy", policy), ("field", field), ("stub", stub)):
        assert proc.poll() is None, f"{name} died:\n{procs.log(name)}"


def run_startup(args, domain, timeout_s=STARTUP_TIMEOUT_S):
    return subprocess.run([PYTHON, *args], env=ros_env(domain), capture_output=True, text=True, timeout=timeout_s)


@pytest.mark.parametrize(
    "params, expected",
    [
        (["model_path:=/nonexistent/model.zip"], "does not exist"),
        (["sigma:=-1.0"], "sigma"),
        (["goal_tolerance_m:=fast"], "goal_tolerance_m"),  # a string for a double parameter
        (["goal_tolerance_m:=20"], "goal_tolerance_m"),  # a whole number is taken as a double, then out of range
    ],
)
def test_policy_node_startup_errors_are_one_line_exit_1(params, expected):
    result = run_startup(node_cmd("policy_node", *params), random_domain())
    assert result.returncode == 1, result.stderr
    errors = [line for line in result.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and expected in errors[0], result.stderr
    assert "Traceback" not in result.stderr


def test_corrupt_model_and_bad_scenario_exit_1(tmp_path):
    corrupt = tmp_path / "model.zip"
    with zipfile.ZipFile(corrupt, "w") as z:
        z.writestr("data", "{}")
        z.writestr("policy.pth", b"\x00" * 64)
    corrupt.write_bytes(corrupt.read_bytes()[:-30])  # truncated
    domain = random_domain()
    result = run_startup(node_cmd("policy_node", f"model_path:={corrupt}"), domain)
    assert result.returncode == 1 and "model.zip" in result.stderr and "Traceback" not in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nroom: {width_m: 15.0, height_m: 15.0}\nstart: [1, 1]\ngoal: [100, 1]\n")
    result = run_startup(node_cmd("perception_stub_node", f"scenario_file:={bad}"), domain)
    assert result.returncode == 1 and "lies inside a wall or outside the map" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    # a map whose image does not exist
    (tmp_path / "building.yaml").write_text("image: missing.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n")
    bad.write_text("name: x\nmap: building.yaml\nstart: [1, 1]\ngoal: [3, 1]\n")
    result = run_startup(node_cmd("perception_stub_node", f"scenario_file:={bad}"), domain)
    errors = [line for line in result.stderr.splitlines() if "error:" in line]
    assert result.returncode == 1 and len(errors) == 1 and "missing.pgm" in errors[0] and "does not exist" in errors[0]
    result = run_startup(node_cmd("comfort_field_node", "resolution_m:=0.001"), domain)
    assert result.returncode == 1 and "resolution_m" in result.stderr and "Traceback" not in result.stderr


# --- in-process: one node and a driver in a private context --------------------------------

def test_rolling_window_follows_the_robot_and_refuses_bad_values(context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter as RclpyParameter

    from rlslm_ros.nodes.comfort_field_node import ComfortFieldNode

    overrides = [
        RclpyParameter("rolling_window", value=True),
        RclpyParameter("width_m", value=4.0),
        RclpyParameter("height_m", value=3.0),
        RclpyParameter("resolution_m", value=0.1),
        RclpyParameter("rate_hz", value=50.0),
        RclpyParameter("saturation", value=0.5),
    ]
    node = ComfortFieldNode(context=context, parameter_overrides=overrides)
    driver = rclpy.create_node("driver", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(driver)
    grids = []
    driver.create_subscription(OccupancyGrid, "social_costmap", grids.append, LATCHED)
    persons_pub = driver.create_publisher(PoseArray, "persons", 10)
    robot_pub = driver.create_publisher(PoseStamped, "robot_pose", 10)
    def feed():
        persons_pub.publish(conv.persons_to_pose_array([[7.0, 5.0, math.pi]], "map"))
        return bool(grids)

    try:
        robot_pub.publish(conv.pose_to_stamped(6.03, 5.0, 0.0, "map"))
        assert spin_until(executor, feed, 15.0)  # two frames confirm the person's track
        grid = grids[-1]
        assert (grid.info.width, grid.info.height) == (40, 30)
        # centred on the robot, snapped to whole 0.1 m cells
        assert (grid.info.origin.position.x, grid.info.origin.position.y) == pytest.approx((4.0, 3.5))
        values = conv.occupancy_to_array(grid)
        # the person 0.97 m ahead of the robot, at column (7.0 - 4.0) / 0.1 = 30, row 15, saturates
        assert values[15, 30] == 100 and values.min() >= 0
        # bad runtime values are refused with a reason and change nothing
        result = node.set_parameters([RclpyParameter("saturation", value=-1.0)])[0]
        assert not result.successful and "saturation" in result.reason
        result = node.set_parameters([RclpyParameter("heading_mode", value="sideways")])[0]
        assert not result.successful and "heading_mode" in result.reason
        assert node.params["saturation"] == 0.5
        # a message in another frame is skipped without a crash; the node keeps publishing
        robot_pub.publish(conv.pose_to_stamped(9.0, 9.0, 0.0, "odom"))
        robot_pub.publish(conv.pose_to_stamped(8.0, 5.0, 0.0, "map"))
        assert spin_until(executor, lambda: grids[-1].info.origin.position.x == pytest.approx(6.0), 15.0)
        # a map does not change a rolling window's size
        map_pub = driver.create_publisher(OccupancyGrid, "map", LATCHED)
        map_pub.publish(conv.map_to_msg(Room(30.0, 20.0).to_map(), "map"))
        assert spin_until(executor, lambda: node.world is not None, 15.0)
        robot_pub.publish(conv.pose_to_stamped(9.0, 5.0, 0.0, "map"))
        assert spin_until(executor, lambda: grids[-1].info.origin.position.x == pytest.approx(7.0), 15.0)
        assert (grids[-1].info.width, grids[-1].info.height) == (40, 30)
    finally:
        executor.shutdown()
        node.destroy_node()
        driver.destroy_node()


def test_costmap_refuses_a_goal_inside_a_person_as_the_policy_does(context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rlslm_ros.nodes.comfort_field_node import ComfortFieldNode

    node = ComfortFieldNode(context=context)
    driver = rclpy.create_node("driver", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(driver)
    persons_pub = driver.create_publisher(PoseArray, "persons", 10)
    goal_pub = driver.create_publisher(PoseStamped, "goal_pose", 10)

    def tracked():
        return node._persons_now().round(9).tolist() if node.people.ready else None

    try:
        assert spin_until(executor, lambda: persons_pub.publish(conv.persons_to_pose_array([[7.0, 5.0, 0.0]], "map"))
                          or tracked() == [[7.0, 5.0, 0.0]], 15.0)
        goal_pub.publish(conv.pose_to_stamped(12.0, 5.0, 0.0, "map"))
        assert spin_until(executor, lambda: node.goal_xy is not None, 15.0)
        goal_pub.publish(conv.pose_to_stamped(7.2, 5.0, 0.0, "map"))  # 0.2 m from the person
        spin_until(executor, lambda: False, 0.5)
        assert node.goal_xy.tolist() == [12.0, 5.0]  # the previous goal stays
        # truncated CDR bytes on /persons (the node reads them raw) are skipped, not fatal
        from rclpy.serialization import serialize_message

        data = serialize_message(conv.persons_to_pose_array([[3.0, 3.0, 0.0], [4.0, 4.0, 0.0]], "map"))
        warned = []
        node._warn = lambda key, message: warned.append(message)
        persons_pub.publish(data[:-20])
        assert spin_until(executor, lambda: warned, 15.0)
        assert warned[0].startswith("persons skipped: corrupt PoseArray: 2 poses need") and len(warned) == 1
        assert tracked() == [[7.0, 5.0, 0.0]]
        # the other two arrive (the person at (7, 5) coasts out after track_max_coast_s)
        assert spin_until(executor, lambda: persons_pub.publish(data) or len(tracked()) == 2, 15.0)
    finally:
        executor.shutdown()
        node.destroy_node()
        driver.destroy_node()


def policy_in_process(context, *overrides):
    from rclpy.parameter import Parameter as RclpyParameter

    from rlslm_ros.nodes.policy_node import PolicyNode

    params = [RclpyParameter("model_path", value=""), *(RclpyParameter(k, value=v) for k, v in overrides)]
    return InProcess(context, PolicyNode(context=context, parameter_overrides=params))


def test_policy_node_is_silent_on_stale_inputs_and_takes_far_goals_in_free_space(context):
    run = policy_in_process(context, ("input_timeout_s", 0.5))
    steps = run.collect(PoseStamped, "step_goal")
    persons_pub = run.publisher(PoseArray, "persons")
    robot_pub = run.publisher(PoseStamped, "robot_pose")
    goal_pub = run.publisher(PoseStamped, "goal_pose", LATCHED)
    node = run.node
    try:
        goal_pub.publish(conv.pose_to_stamped(10.0, 5.0, 0.0, "map"))
        run.spin(lambda: node.tracker.goal_xy is not None, 5.0)
        # no persons or robot_pose yet: nothing, and after the goal alone still nothing
        time.sleep(0.6)
        run.spin()
        assert steps == []
        persons_pub.publish(conv.persons_to_pose_array(np.zeros((0, 3)), "map"))
        robot_pub.publish(conv.pose_to_stamped(2.0, 5.0, 0.0, "map"))
        assert run.spin(lambda: steps, 5.0)
        x, y, yaw = conv.pose_from_stamped(steps[0], "map").value
        assert (x, y, yaw) == pytest.approx((2.45, 5.0, 0.0))  # straight at the goal, free space
        # persons and robot pose go stale: nothing more, even for a new goal
        time.sleep(0.6)
        goal_pub.publish(conv.pose_to_stamped(8.0, 9.0, 0.0, "map"))
        run.spin(lambda: len(steps) > 1, 1.0)
        assert len(steps) == 1 and run.warned("no step goals: persons, robot_pose missing or older than 0.5 s")
        # without a map there are no bounds: a goal at (-998, 253) from (-1000, 250) is pursued
        goal_pub.publish(conv.pose_to_stamped(-998.0, 253.0, 0.0, "map"))
        for _ in range(3):
            persons_pub.publish(conv.persons_to_pose_array(np.zeros((0, 3)), "map"))
            robot_pub.publish(conv.pose_to_stamped(-1000.0, 250.0, 0.0, "map"))
            run.spin(timeout_s=0.1)
        assert run.spin(lambda: len(steps) > 1, 5.0)
        x, y, _ = conv.pose_from_stamped(steps[-1], "map").value
        assert math.dist((x, y), (-1000.0, 250.0)) == pytest.approx(STEP_M)
        assert math.dist((x, y), (-998.0, 253.0)) < math.dist((-1000.0, 250.0), (-998.0, 253.0))
    finally:
        run.close()


def room_map(*obstacles, width=15.0, height=15.0):
    from rlslm_ros.core.world import StaticMap

    base = Room(width, height).to_map()
    return StaticMap.from_obstacles(list(obstacles), base=base) if obstacles else base


def grid_of(world, frame="map"):
    return conv.map_to_msg(world, frame)


def test_policy_node_with_a_map_refuses_bad_maps_and_goals_and_swaps_maps_whole(context):
    """The bad map input, in process: each bad map and goal gets its one-line reason, nothing
    is published from it, the map in use stays; a new map mid-run is swapped in whole."""
    import array

    from rlslm_ros.core.world import Obstacle

    run = policy_in_process(context, ("warn_throttle_s", 0.0))
    node = run.node
    steps = run.collect(PoseStamped, "step_goal")
    status = run.collect(String, "policy_status", LATCHED)
    map_pub = run.publisher(OccupancyGrid, "map", LATCHED)
    persons_pub = run.publisher(PoseArray, "persons", SENSOR)  # a best-effort detector gets through
    robot_pub = run.publisher(PoseStamped, "robot_pose")
    goal_pub = run.publisher(PoseStamped, "goal_pose")
    robot = [2.0, 5.0]

    def feed():
        persons_pub.publish(conv.persons_to_pose_array([[5.0, 12.0, 0.0]], "map"))
        robot_pub.publish(conv.pose_to_stamped(*robot, 0.0, "map"))
        return False

    def pump(predicate, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            feed()
            if run.spin(predicate, 0.1):
                return True
        return predicate()

    try:
        room = room_map()
        map_pub.publish(grid_of(room))
        assert pump(lambda: node.world is not None)
        assert node.world.data.shape == room.data.shape and node.tracker.policy.world is node.world
        # goals: in a wall, too close to one, then a good one
        for goal, reason in (((15.1, 5.0), "goal (15.10, 5.00) refused: inside a wall or outside the map"),
                             ((-40.0, 5.0), "goal (-40.00, 5.00) refused: inside a wall or outside the map"),
                             ((14.9, 5.0), "refused: 0.10 m from a wall, closer than the robot's radius 0.3 m")):
            goal_pub.publish(conv.pose_to_stamped(*goal, 0.0, "map"))
            assert pump(lambda r=reason: run.warned(r)), run.warnings
        assert steps == [] and node.tracker.goal_xy is None
        goal_pub.publish(conv.pose_to_stamped(12.0, 5.0, 0.0, "map"))
        assert pump(lambda: steps)
        assert conv.pose_from_stamped(steps[-1], "map").value == pytest.approx((2.45, 5.0, 0.0))

        # bad maps: each refused with its reason, the room stays in use, no step goal from it
        in_use = node.world
        bad = []
        huge = OccupancyGrid()
        huge.header.frame_id = "map"
        huge.info.width = huge.info.height = 4000
        huge.info.resolution = 0.05
        huge.data = array.array("b", bytes(4000 * 4000))
        bad.append((huge, "map refused: 4000x4000 = 16000000 cells exceed the limit of 4194304 cells"))
        short = grid_of(room)
        short.data = short.data[:-1]
        bad.append((short, "map refused: data holds 97343 cells, but width x height is 312 x 312 = 97344"))
        bad.append((grid_of(room, "odom"), "map refused: frame 'odom' is not 'map'"))
        nan_origin = grid_of(room)
        nan_origin.info.origin.position.x = math.nan
        bad.append((nan_origin, "map refused: the map origin has a NaN or inf coordinate"))
        zero = grid_of(room)
        zero.info.resolution = 0.0
        bad.append((zero, "map refused: resolution 0.0 is not a finite number > 0"))
        unknown = grid_of(room)
        unknown.data = array.array("b", [-1] * len(unknown.data))
        bad.append((unknown, "map refused: no free cell: every cell is occupied or unknown"))
        for msg, reason in bad:
            n_steps = len(steps)
            map_pub.publish(msg)
            assert pump(lambda r=reason: run.warned(r), 20.0), run.warnings[-5:]
            assert [w for w in run.warned(reason) if "\n" in w] == [] and run.warned("the previous map stays")
            assert node.world is in_use and len(steps) == n_steps
        assert node.maps.take() is None

        # the robot in a wall: kept, with a warning
        robot[:] = [15.2, 5.0]
        assert pump(lambda: run.warned("robot_pose (15.20, 5.00) is inside a wall or outside the map"))
        robot[:] = [2.45, 5.0]  # on the first step goal: the next one goes straight on, to (2.9, 5)
        assert pump(lambda: conv.pose_from_stamped(steps[-1], "map").value == pytest.approx((2.9, 5.0, 0.0)))

        # a new map mid-run: a wall appears across the pending step; it is re-chosen on the new map
        wall = Obstacle("wall", points=((3.2, 3.5), (3.2, 6.5)), thickness_m=0.2)
        walled = room_map(wall)
        assert not walled.segments_free(np.array([2.45, 5.0]), np.array([2.9, 5.0]), 0.3)
        map_pub.publish(grid_of(walled))
        assert pump(lambda: node.world is not in_use)
        assert np.array_equal(node.world.data, walled.data) and node.tracker.policy.world is node.world
        assert pump(lambda: conv.pose_from_stamped(steps[-1], "map").value[:2] != pytest.approx((2.9, 5.0)))
        x, y, _ = conv.pose_from_stamped(steps[-1], "map").value
        assert math.dist((x, y), (2.45, 5.0)) == pytest.approx(STEP_M)  # from the same origin
        assert walled.segments_free(np.array([2.45, 5.0]), np.array([x, y]), 0.3)

        # a map on which the goal lies in a wall drops the goal: no more step goals
        blocked = room_map(Obstacle("rectangle", center=(12.0, 5.0), size=(2.0, 2.0)))
        map_pub.publish(grid_of(blocked))
        assert pump(lambda: run.warned("goal (12.00, 5.00) dropped: on the new map it is inside a wall"))
        assert node.tracker.goal_xy is None and pump(lambda: status[-1].data == "idle")
        n_steps = len(steps)
        pump(lambda: False, 1.0)
        assert len(steps) == n_steps
        # a goal that no path reaches from the robot is refused
        island = room_map(Obstacle("wall", points=((8.0, 0.0), (8.0, 15.0)), thickness_m=0.4))
        map_pub.publish(grid_of(island))
        assert pump(lambda: np.array_equal(node.world.data, island.data))
        goal_pub.publish(conv.pose_to_stamped(12.0, 5.0, 0.0, "map"))
        assert pump(lambda: run.warned("goal (12.00, 5.00) refused: no path for the robot (radius 0.3 m) reaches it "
                                       "from (2.45, 5.00)"))
        assert "Traceback" not in "".join(run.warnings)
    finally:
        run.close()


def test_policy_node_tracks_persons_coasts_through_a_dropout_and_shows_the_tracks(context):
    from visualization_msgs.msg import Marker, MarkerArray

    run = policy_in_process(context)
    node = run.node
    steps = run.collect(PoseStamped, "step_goal")
    markers = run.collect(MarkerArray, "person_markers")
    persons_pub = run.publisher(PoseArray, "persons", SENSOR)
    robot_pub = run.publisher(PoseStamped, "robot_pose")
    goal_pub = run.publisher(PoseStamped, "goal_pose", LATCHED)
    t0 = time.time()

    def frame(detected=True, x0=4.0):
        t = time.time() - t0
        crowd = [[x0 + 0.8 * t, 8.0, 0.0]] if detected else []  # walking +x at 0.8 m/s
        persons_pub.publish(conv.persons_to_pose_array(np.array(crowd).reshape(-1, 3), "map", conv.time_to_msg(t0 + t)))
        # the robot is wherever its latest step goal was (it walks a step per frame)
        x, y, _ = conv.pose_from_stamped(steps[-1], "map").value if steps else (2.0, 5.0, 0.0)
        robot_pub.publish(conv.pose_to_stamped(x, y, 0.0, "map"))

    def pump(seconds, detected=True):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            frame(detected)
            run.spin(timeout_s=0.1)

    try:
        goal_pub.publish(conv.pose_to_stamped(12.0, 5.0, 0.0, "map"))
        pump(1.5)
        assert steps, run.warnings
        persons = node.tracker.persons
        assert persons.shape == (1, 5) and persons[0, 3] == pytest.approx(0.8, abs=0.15)  # the velocity
        # markers: a cylinder, a velocity arrow and the id of the one track
        adds = [m for m in markers[-1].markers if m.action == Marker.ADD]
        assert sorted(m.ns for m in adds) == ["track_body", "track_id", "track_velocity"]
        track_id = int(adds[0].id)
        # the detector misses the person for 0.5 s: the track coasts, the node keeps deciding
        n_steps = len(steps)
        pump(0.5, detected=False)
        assert node.people.ready and node.tracker.persons.shape == (1, 5)
        assert node.tracker.persons[0, 0] == pytest.approx(4.0 + 0.8 * (time.time() - t0), abs=0.3)
        assert len(steps) > n_steps and not run.warned("no step goals")
        pump(0.3)
        assert len(node.people.tracks_at(time.monotonic())) == 1  # detected again: the same track
        # gone for longer than track_max_coast_s: the track ends and its markers are deleted
        pump(2.0, detected=False)
        assert len(node.tracker.persons) == 0
        deleted = [(m.ns, m.id) for msg in markers for m in msg.markers if m.action == Marker.DELETE]
        assert sorted(deleted) == [(ns, track_id) for ns in ("track_body", "track_id", "track_velocity")]
    finally:
        run.close()


def test_comfort_field_grid_covers_the_map_then_follows_a_new_one(context):
    from rlslm_ros.core.world import StaticMap
    from rlslm_ros.nodes.comfort_field_node import ComfortFieldNode

    run = InProcess(context, ComfortFieldNode(context=context))
    grids = run.collect(OccupancyGrid, "social_costmap", LATCHED)
    map_pub = run.publisher(OccupancyGrid, "map", LATCHED)
    persons_pub = run.publisher(PoseArray, "persons", SENSOR)

    def fed(predicate):
        def step():
            persons_pub.publish(conv.persons_to_pose_array([[-992.0, 251.0, 0.0]], "map"))
            return predicate()
        return step

    try:
        assert run.spin(fed(lambda: grids), 15.0)
        assert (grids[-1].info.width, grids[-1].info.height) == (300, 300)  # no map yet: the fixed grid
        # a map far from the origin, rotated by 90 degrees: the grid covers its axis-aligned extent
        world = StaticMap(np.zeros((40, 100), dtype=np.int8), 0.1, (-990.0, 248.0), math.pi / 2, "map")
        map_pub.publish(conv.map_to_msg(world, "map"))
        assert run.spin(fed(lambda: grids[-1].info.width == 80), 15.0), run.warnings
        info = grids[-1].info
        assert (info.width, info.height, info.resolution) == (80, 200, pytest.approx(0.05))
        assert (info.origin.position.x, info.origin.position.y) == pytest.approx((-994.0, 248.0))
        values = conv.occupancy_to_array(grids[-1])
        assert values.min() >= 0 and values.max() == 100  # the person at (-992, 251) saturates its cell
        # a bad map leaves the grid as it is
        bad = conv.map_to_msg(world, "map")
        bad.info.origin.orientation.x = 0.5
        map_pub.publish(bad)
        assert run.spin(fed(lambda: run.warned("map refused: the map origin's orientation is not planar")), 15.0)
        assert node_grid_is(grids, 80, 200)
    finally:
        run.close()


def node_grid_is(grids, width, height):
    return (grids[-1].info.width, grids[-1].info.height) == (width, height)


def test_stub_latches_the_scenario_map_plays_an_orca_crowd_and_skips_step_goals_in_walls(context, tmp_path):
    from rclpy.parameter import Parameter as RclpyParameter
    from visualization_msgs.msg import MarkerArray

    from rlslm_ros.core.world import StaticMap
    from rlslm_ros.nodes.perception_stub_node import PerceptionStubNode

    scenario = tmp_path / "crossing.yaml"
    scenario.write_text("""\
name: crossing
room: {width_m: 10.0, height_m: 6.0}
start: [1.0, 3.0]
goal: [9.0, 3.0]
crowd: {model: orca, preferred_speed_mps: 0.8}
persons:
  - {x: 5.0, y: 1.0, yaw: 1.5708, goal: [5.0, 5.0]}
""")
    stub = PerceptionStubNode(context=context, parameter_overrides=[
        RclpyParameter("scenario_file", value=str(scenario)), RclpyParameter("simulate_robot", value=True),
        RclpyParameter("rate_hz", value=20.0), RclpyParameter("robot_speed_mps", value=5.0)])
    run = InProcess(context, stub)
    maps = run.collect(OccupancyGrid, "map", LATCHED)  # joins after the map went out: latched
    truth = run.collect(MarkerArray, "stub_person_markers")
    persons = run.collect(PoseArray, "persons")
    robot = run.collect(PoseStamped, "robot_pose")
    step_pub = run.publisher(PoseStamped, "step_goal")
    try:
        assert run.spin(lambda: maps and len(persons) > 20 and truth and robot, 15.0)
        world = conv.map_to_msg(load_scenario(scenario).static_map, "map")
        got = conv.map_from_msg(maps[0], "map", None, StaticMap.from_occupancy_grid).value
        assert len(maps) == 1 and list(maps[0].data) == list(world.data) and got.bounds() == pytest.approx(
            (-0.3, -0.3, 10.3, 6.3))
        # the person walks to its goal at 0.8 m/s (ORCA), never into a wall
        ys = [conv.persons_from_pose_array(m, "map").value[0, 1] for m in persons]
        assert ys[-1] > ys[0] + 0.5 and max(ys) <= 5.0 + 1e-6
        # a step goal inside a wall is skipped with the reason; one inside the room is driven to
        step_pub.publish(conv.pose_to_stamped(10.1, 3.0, 0.0, "map"))
        assert run.spin(lambda: run.warned("step_goal skipped: (10.10, 3.00) is inside a wall or outside the map"), 5.0)
        step_pub.publish(conv.pose_to_stamped(1.45, 3.0, 0.0, "map"))
        assert run.spin(lambda: conv.pose_from_stamped(robot[-1], "map").value[:2] == pytest.approx((1.45, 3.0)), 5.0)
    finally:
        run.close()


def test_policy_node_publishes_a_stay_at_the_robot_then_decides_again_after_one_step_duration(context):
    class Scripted:
        """A policy that stays once, then takes a half step, then full steps."""

        def __init__(self, world):
            self.moves, self.world = [(0.0, 0.0), (0.225, math.pi / 2)], world

        def next_step(self, robot_xy, robot_yaw, goal_xy, persons, sigma):
            return self.moves.pop(0) if self.moves else (STEP_M, 0.0)

        def with_world(self, world):
            return self

        def predicted_path(self, origin, yaw, goal, persons, sigma, max_steps):
            return np.array([origin, goal])

    run = policy_in_process(context, ("check_rate_hz", 50.0))
    node = run.node
    node.tracker.policy = Scripted(None)
    steps = run.collect(PoseStamped, "step_goal")
    persons_pub = run.publisher(PoseArray, "persons")
    robot_pub = run.publisher(PoseStamped, "robot_pose")
    goal_pub = run.publisher(PoseStamped, "goal_pose", LATCHED)
    try:
        goal_pub.publish(conv.pose_to_stamped(10.0, 5.0, 0.0, "map"))
        for _ in range(3):
            persons_pub.publish(conv.persons_to_pose_array(np.zeros((0, 3)), "map"))
            robot_pub.publish(conv.pose_to_stamped(2.0, 5.0, 0.7, "map"))
            run.spin(timeout_s=0.05)

        def feed_until(count):
            def check():
                persons_pub.publish(conv.persons_to_pose_array(np.zeros((0, 3)), "map"))
                return len(steps) >= count
            return check

        assert run.spin(feed_until(1), 5.0)
        # the stay: a step goal where the robot stands, oriented as the robot
        assert conv.pose_from_stamped(steps[0], "map").value == pytest.approx((2.0, 5.0, 0.7))
        # the robot does not move; after one step duration (0.45 s) the next move comes: the half step
        assert run.spin(feed_until(2), 5.0)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in steps]
        assert stamps[1] - stamps[0] == pytest.approx(0.45, abs=0.08)  # the check runs at 50 Hz
        assert conv.pose_from_stamped(steps[1], "map").value == pytest.approx((2.0, 5.225, math.pi / 2))
        robot_pub.publish(conv.pose_to_stamped(2.0, 5.225, math.pi / 2, "map"))  # reached like a full step
        assert run.spin(feed_until(3), 5.0)
        assert conv.pose_from_stamped(steps[2], "map").value == pytest.approx((2.45, 5.225, 0.0))
    finally:
        run.close()
