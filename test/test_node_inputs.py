"""The nodes' new inputs without a ROS graph: the map message (its refusals and the round trip),
the map checks of goals and robot poses, map preparation and swapping, the person tracks (stamps,
orientation modes, warm-up, coasting) and the track markers."""

import array
import math
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import OccupancyGrid
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from rlslm_ros.core.people.tracking import TrackerParams
from rlslm_ros.core.scenario import Room
from rlslm_ros.core.world import MAX_MAP_CELLS, Obstacle, StaticMap
from rlslm_ros.node_logic import input_checks as checks
from rlslm_ros.node_logic.costmap import GridSpec
from rlslm_ros.node_logic.map_updates import MapUpdates, same_map
from rlslm_ros.node_logic.person_tracks import PersonTracks, yaw_given
from rlslm_ros.ros import conversions as conv

FRAME = "map"
ROOM = Room(15.0, 15.0).to_map()
BUILD = StaticMap.from_occupancy_grid
NS = 1_000_000_000


def grid_msg(width=4, height=3, resolution=0.5, origin=(1.0, -2.0, 0.0), frame=FRAME, data=None):
    msg = OccupancyGrid()
    msg.header.frame_id = frame
    msg.info.width, msg.info.height, msg.info.resolution = width, height, resolution
    msg.info.origin = conv.pose_to_msg(*origin)
    msg.data = array.array("b", bytes(width * height)) if data is None else data
    return msg


# --- the map message -------------------------------------------------------------------------

def test_map_round_trip_through_cdr_keeps_every_cell_and_the_rotated_origin():
    walls = StaticMap.from_obstacles([Obstacle("circle", center=(4.0, 4.0), radius_m=0.5)], base=ROOM)
    rotated = StaticMap(walls.data, 0.05, (-3.0, 250.0), 0.3, FRAME)
    for world in (walls, rotated):
        msg = deserialize_message(serialize_message(conv.map_to_msg(world, FRAME)), OccupancyGrid)
        result = conv.map_from_msg(msg, "/map", None, BUILD)
        assert result.ok, result.reason
        back = result.value
        assert same_map(back, world) and back.resolution_m == 0.05  # the float32 field's decimal
        np.testing.assert_array_equal(back.data, world.data)
        assert back.origin_yaw_rad == pytest.approx(world.origin_yaw_rad)
    assert not same_map(walls, ROOM) and same_map(None, None) and not same_map(ROOM, None)


@pytest.mark.parametrize("change, reason", [
    (dict(frame="odom"), "frame 'odom' is not 'map'"),
    (dict(width=0), "the map is 0x3 cells: empty"),
    (dict(data=array.array("b", bytes(11))), "data holds 11 cells, but width x height is 4 x 3 = 12"),
    (dict(resolution=0.0), "resolution 0.0 is not a finite number > 0"),
    (dict(resolution=math.nan), "resolution nan is not a finite number > 0"),
    (dict(resolution=-0.05), "is not a finite number > 0"),
    (dict(resolution=math.inf), "resolution inf is not a finite number > 0"),
    (dict(data=array.array("b", [0] * 11 + [-7])), "cell values must lie in -1..100, got -7..0"),
    (dict(data=array.array("b", [0] * 11 + [101])), "cell values must lie in -1..100, got 0..101"),
])
def test_bad_maps_are_refused_with_a_one_line_reason(change, reason):
    fields = dict(width=4, height=3, resolution=0.5, frame=FRAME, data=None)
    fields.update(change)
    if fields["data"] is None:
        fields["data"] = array.array("b", bytes(max(fields["width"], 0) * fields["height"]))
    result = conv.map_from_msg(grid_msg(**fields), FRAME, MAX_MAP_CELLS, BUILD)
    assert not result.ok and reason in result.reason and "\n" not in result.reason, result.reason


def test_a_nan_tilted_or_far_away_origin_is_refused():
    for q, reason in (((0.0, 0.0, 0.0, 0.0), "quaternion norm 0 is ~zero"),
                      ((0.0, 0.0, math.nan, 1.0), "NaN or inf component"),
                      ((0.0, math.sin(0.1), 0.0, math.cos(0.1)), "not planar: it tilts the grid 11.46 deg")):
        msg = grid_msg()
        msg.info.origin.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
        result = conv.map_from_msg(msg, FRAME, None, BUILD)
        assert not result.ok and reason in result.reason, result.reason
    for x, reason in ((math.nan, "the map origin has a NaN or inf coordinate"), (2e6, "is beyond 1e+06 m")):
        msg = grid_msg()
        msg.info.origin.position.x = x
        assert reason in conv.map_from_msg(msg, FRAME, None, BUILD).reason
    msg = grid_msg(resolution=1e6)  # 4 cells of 1000 km
    assert "reaches beyond 1e+06 m" in conv.map_from_msg(msg, FRAME).reason
    msg = grid_msg()
    msg.info.origin.position.z = math.inf
    assert "NaN or inf z" in conv.map_from_msg(msg, FRAME).reason


def test_a_4000_by_4000_map_is_refused_before_its_cells_are_read():
    msg = grid_msg(width=4000, height=4000, data=array.array("b", bytes(10)))  # the count is checked first
    result = conv.map_from_msg(msg, FRAME, MAX_MAP_CELLS, BUILD)
    assert result.reason == "4000x4000 = 16000000 cells exceed the limit of 4194304 cells"
    assert "exceed the limit of 100 cells" in conv.map_from_msg(grid_msg(width=20, height=6), FRAME, 100).reason
    plain = conv.map_from_msg(grid_msg(), FRAME)  # without a builder: the checked fields
    assert plain.ok and isinstance(plain.value, conv.MapGrid) and plain.value.data.dtype == np.int8


# --- map checks of goals and robot poses -------------------------------------------------------

WALLED = StaticMap.from_obstacles([Obstacle("wall", points=((7.5, -1.0), (7.5, 16.0)), thickness_m=0.2)], base=ROOM)


def test_goal_refusal_with_a_map():
    assert checks.goal_refusal_reason((15.2, 5.0), None, ROOM) == "inside a wall or outside the map"
    assert checks.goal_refusal_reason((-40.0, 5.0), None, ROOM) == "inside a wall or outside the map"
    assert checks.goal_refusal_reason((14.8, 5.0), None, ROOM) == \
        "0.20 m from a wall, closer than the robot's radius 0.3 m"
    assert checks.goal_refusal_reason((14.7, 5.0), None, ROOM) is None  # exactly the radius: fits
    # the wall at x = 7.5 splits the room in two: no path from the left half to the right one
    assert checks.goal_refusal_reason((10.0, 5.0), None, WALLED, robot_xy=(3.0, 5.0)) == \
        "no path for the robot (radius 0.3 m) reaches it from (3.00, 5.00)"
    assert checks.goal_refusal_reason((10.0, 5.0), None, WALLED, robot_xy=(12.0, 1.0)) is None
    assert checks.goal_refusal_reason((10.0, 5.0), None, WALLED) is None  # robot unknown: not judged
    assert checks.goal_refusal_reason((10.0, 5.0), None, WALLED, robot_xy=(7.5, 5.0)) is None  # robot in the wall
    # without a map, any finite goal is fine: unbounded free space, coordinates anywhere
    assert checks.goal_refusal_reason((-998.0, 253.0), None, None, robot_xy=(1e5, 3.0)) is None
    # persons after the map: the robot at the goal would touch a person
    persons = np.array([[10.3, 5.0, 0.0, 0.5, 0.0]])
    assert checks.goal_refusal_reason((10.0, 5.0), persons, WALLED, robot_xy=(12.0, 1.0)) == \
        "too close to person 0 (0.30 m from the person, less than 0.60 m)"


def test_robot_pose_in_a_wall_is_warned_about():
    assert checks.robot_in_wall_reason((7.5, 5.0), WALLED) == \
        "robot_pose (7.50, 5.00) is inside a wall or outside the map (pose kept; steps keep off the walls)"
    assert "0.10 m from a wall" in checks.robot_in_wall_reason((7.3, 5.0), WALLED)
    assert checks.robot_in_wall_reason((5.0, 5.0), WALLED) is None
    assert checks.robot_in_wall_reason((1e6, 5.0), None) is None
    assert checks.wall_reason((7.3, 5.0), WALLED, 0.0) is None  # a point, not a disc: in free space


def test_the_costmap_grid_covers_a_map():
    spec = GridSpec.covering(ROOM.bounds(), 0.05)
    assert (spec.origin_x_m, spec.origin_y_m, spec.width_cells, spec.height_cells) == pytest.approx(
        (-0.3, -0.3, 312, 312))
    rotated = StaticMap(np.zeros((10, 20), dtype=np.int8), 0.5, (100.0, -50.0), math.pi / 2)
    spec = GridSpec.covering(rotated.bounds(), 0.1)
    assert (spec.origin_x_m, spec.origin_y_m) == pytest.approx((95.0, -50.0))
    assert (spec.width_cells, spec.height_cells) == (50, 100)
    with pytest.raises(ValueError, match="exceed"):
        GridSpec.covering((0.0, 0.0, 1000.0, 1000.0), 0.05)


# --- map preparation and the swap -----------------------------------------------------------

def test_maps_are_prepared_in_the_background_and_taken_whole():
    errors = []
    updates = MapUpdates(0.3, on_error=errors.append)
    try:
        assert updates.take() is None
        walled = StaticMap(WALLED.data, WALLED.resolution_m, WALLED.origin_xy_m, frame_id=FRAME)
        assert updates.submit(walled, None, goal_xy=(3.0, 5.0))
        deadline = time.monotonic() + 30.0
        taken = None
        while taken is None and time.monotonic() < deadline:
            taken = updates.take()
            time.sleep(0.01)
        assert taken is walled and updates.take() is None and not errors
        # the tables and the goal's distance field were built off the caller's thread
        assert "tables" in walled._cache and list(walled._cache["geodesic"]) == [(3.0, 5.0, 0.3)]
        assert not updates.submit(WALLED, walled)  # the same map again: nothing to do
        assert updates.submit(ROOM, walled, goal_xy=(15.5, 5.0))  # a goal in a wall does not fail it
        while updates.busy and time.monotonic() < deadline:
            time.sleep(0.01)
        assert updates.take() is ROOM and not errors
    finally:
        updates.close()


def test_a_newer_map_replaces_one_being_prepared():
    started, release = threading.Event(), threading.Event()

    class SlowMap(StaticMap):
        def kernel_tables(self):
            started.set()
            release.wait(10.0)
            return super().kernel_tables()

    slow = SlowMap(ROOM.data, ROOM.resolution_m, ROOM.origin_xy_m, frame_id=FRAME)
    updates = MapUpdates(0.3)
    try:
        updates.submit(slow, None)
        assert started.wait(10.0)
        updates.submit(WALLED, None)
        release.set()
        deadline = time.monotonic() + 30.0
        while updates.busy and time.monotonic() < deadline:
            time.sleep(0.01)
        assert updates.take() is WALLED and updates.take() is None  # the older one never came out
    finally:
        release.set()
        updates.close()


# --- person tracks ----------------------------------------------------------------------------

def test_detection_yaw_modes():
    identity = np.array([True, False])
    assert yaw_given("pose", identity).tolist() == [True, True]
    assert yaw_given("velocity", identity).tolist() == [False, False]
    assert yaw_given("auto", identity).tolist() == [False, True]
    with pytest.raises(ValueError, match="detection_yaw"):
        yaw_given("north", identity)


def walk(tracks, frames, x0=2.0, vx=1.0, rate_hz=10.0, t0_s=1000.0, yaw=0.0, identity=True, dropout=()):
    """Feed ``frames`` detection frames of one person walking along +x; return the warnings."""
    warnings = []
    for i in range(frames):
        t = t0_s + i / rate_hz
        det = np.zeros((0, 3)) if i in dropout else np.array([[x0 + vx * i / rate_hz, 5.0, yaw]])
        warnings += tracks.update(det, np.full(len(det), identity), int(round(t * NS)), t)
    return warnings


def test_tracks_give_velocities_face_the_motion_and_coast_through_a_dropout():
    tracks = PersonTracks(TrackerParams(), "auto")
    assert not tracks.ready and tracks.persons_at(0.0).shape == (0, 5)
    walk(tracks, 1)
    assert not tracks.ready  # a tentative track: not yet "nobody there"
    walk(tracks, 30, t0_s=1000.1, x0=2.1)
    assert tracks.ready
    (x, y, yaw, vx, vy), = tracks.persons_at(1000.1 + 29 / 10.0)
    assert (x, vx, vy) == pytest.approx((2.1 + 2.9, 1.0, 0.0), abs=0.05)
    assert yaw == pytest.approx(0.0, abs=0.05)  # identity quaternions: the yaw follows the motion
    # asked for 0.5 s later (no frame since), the track is predicted along its velocity
    later = tracks.persons_at(1000.1 + 29 / 10.0 + 0.5)
    assert later[0, 0] == pytest.approx(x + 0.5 * vx, abs=1e-9)
    # a dropout of 0.5 s (shorter than max_coast_s): the same track, coasted
    ids = tracks.tracks_at(1003.0).ids.tolist()
    walk(tracks, 10, x0=5.1, t0_s=1003.1, dropout=range(0, 5))
    assert tracks.tracks_at(1004.0).ids.tolist() == ids and tracks.ready


def test_a_standing_person_seen_through_detector_noise_stands_and_a_slow_walker_walks():
    # 5 cm of noise per detection at 10 Hz: the track of a standing person has a speed of its own
    rng = np.random.default_rng(3)
    noisy = PersonTracks(TrackerParams(), "auto")
    raw, passed = [], []
    for i in range(300):
        t = 1000.0 + i / 10.0
        det = np.array([[2.0, 5.0, 0.0]]) + np.r_[rng.normal(0.0, 0.05, 2), 0.0]
        noisy.update(det, np.array([True]), int(round(t * NS)), t)
        if i >= 30:
            raw.append(np.hypot(*noisy.tracks_at(t).velocity_mps[0]))
            passed.append(np.hypot(*noisy.persons_at(t)[0, 3:5]))
    assert np.mean(np.array(raw) > 0.05) > 0.3  # above the shield's walking speed much of the time
    assert np.mean(np.array(passed) == 0.0) >= 0.9  # passed on standing nearly always
    # a person walking at 0.3 m/s keeps their velocity; with the threshold off, noise passes too
    slow = PersonTracks(TrackerParams(), "auto")
    walk(slow, 30, vx=0.3)
    assert slow.persons_at(1002.9)[0, 3] == pytest.approx(0.3, abs=0.05)
    off = PersonTracks(TrackerParams(), "auto", standing_max_mps=0.0)
    walk(off, 30, vx=0.1)
    assert off.persons_at(1002.9)[0, 3] == pytest.approx(0.1, abs=0.03)
    assert PersonTracks(TrackerParams(), "auto").standing_max_mps == 0.15
    with pytest.raises(ValueError, match="standing_max_mps"):
        PersonTracks(TrackerParams(), "auto", standing_max_mps=-0.1)
    off.reconfigure(TrackerParams(), "auto", 0.2)
    assert off.standing_max_mps == 0.2


def test_given_orientations_are_kept_and_velocity_mode_ignores_them():
    pose = PersonTracks(TrackerParams(), "pose")
    walk(pose, 20, yaw=2.0, identity=False)
    assert pose.persons_at(1002.0)[0, 2] == pytest.approx(2.0)
    velocity = PersonTracks(TrackerParams(), "velocity")
    walk(velocity, 20, yaw=2.0, identity=False)
    assert velocity.persons_at(1002.0)[0, 2] == pytest.approx(0.0, abs=0.05)


def test_stamps_that_go_back_restart_the_tracks_and_unset_stamps_use_the_receive_time():
    tracks = PersonTracks(TrackerParams(), "auto")
    walk(tracks, 10)
    first = tracks.tracks_at(1001.0).ids.tolist()
    warnings = walk(tracks, 3, t0_s=995.0)  # a clock stepped back 6 s
    assert warnings[0] == "persons stamp went back 5.900 s: tracks restarted" and tracks.restarts == 1
    walk(tracks, 3, t0_s=995.3, x0=2.3)
    assert tracks.ready and tracks.tracks_at(996.0).ids.tolist() != first  # new ids, never reused
    small = walk(tracks, 1, t0_s=995.5 - 0.02)  # 20 ms back: the tracker skips the frame, no restart
    assert small == ["stamp went back 0.02 s: frame skipped"] and tracks.restarts == 1
    # unset stamps (0): the receive time orders the frames
    unset = PersonTracks(TrackerParams(), "auto")
    for i in range(10):
        unset.update(np.array([[2.0 + 0.1 * i, 5.0, 0.0]]), np.array([True]), 0, 50.0 + 0.1 * i)
    assert unset.persons_at(51.0)[0, 3] == pytest.approx(1.0, abs=0.1)
    switched = unset.update(np.array([[3.0, 5.0, 0.0]]), np.array([True]), 1_700_000_000 * NS, 51.0)
    assert switched == ["persons stamps switched between set and unset: tracks restarted"]


def test_bad_detections_never_give_nan_nor_a_fast_track():
    rng = np.random.default_rng(14)
    tracks = PersonTracks(TrackerParams(), "auto")
    warnings = walk(tracks, 10)
    t = 1001.0
    bursts = [np.array([[2.0 + 5.0, 5.0, 0.0]])]  # a jump of 5 m
    bursts.append(np.column_stack([rng.uniform(-50, 50, (1000, 2)), np.zeros(1000)]))  # 1,000 detections
    bursts.append(np.array([[3.0, 5.0, 0.0]] * 6))  # duplicates
    for det in bursts:
        t += 0.1
        warnings += tracks.update(det, np.ones(len(det), bool), int(t * NS), t)
    for i in range(250):  # a 500 Hz burst, 0.5 s
        t += 0.002
        warnings += tracks.update(np.array([[3.0 + 0.002 * i, 5.0, 0.0]]), np.array([True]), int(t * NS), t)
    persons = tracks.persons_at(t)
    assert np.all(np.isfinite(persons)) and len(persons) >= 1
    assert np.hypot(persons[:, 3], persons[:, 4]).max() <= TrackerParams().max_speed_mps
    text = " | ".join(warnings)
    assert "new track" in text and "duplicate detections" in text, text


# --- markers of the tracks ------------------------------------------------------------------

def test_track_markers_show_body_velocity_and_id_and_delete_ended_tracks():
    msg = conv.tracks_to_markers([7, 2**31 + 3], [[1.0, 2.0], [3.0, 4.0]], [[0.0, 1.5], [0.0, 0.0]], FRAME,
                                 gone_ids=[5])
    back = deserialize_message(serialize_message(msg), MarkerArray)
    deletes = [m for m in back.markers if m.action == Marker.DELETE]
    assert sorted((m.ns, m.id) for m in deletes) == [("track_body", 5), ("track_id", 5), ("track_velocity", 5)]
    adds = {(m.ns, m.id): m for m in back.markers if m.action == Marker.ADD}
    assert set(adds) == {(ns, i) for ns in conv.TRACK_NAMESPACES for i in (7, 3)}
    body, arrow, text = adds[("track_body", 7)], adds[("track_velocity", 7)], adds[("track_id", 7)]
    assert body.type == Marker.CYLINDER and body.scale.x == pytest.approx(0.6)
    assert (body.pose.position.x, body.pose.position.y) == (1.0, 2.0)
    assert arrow.type == Marker.ARROW and arrow.scale.x == pytest.approx(1.5)  # one second of motion
    assert conv.yaw_from_quaternion(arrow.pose.orientation).value == pytest.approx(math.pi / 2)
    assert text.type == Marker.TEXT_VIEW_FACING and text.text == "7"
    assert adds[("track_velocity", 3)].scale.x > 0 and adds[("track_id", 3)].text == str(2**31 + 3)
    with pytest.raises(ValueError, match="finite"):
        conv.tracks_to_markers([1], [[math.nan, 0.0]], [[0.0, 0.0]], FRAME)
    with pytest.raises(ValueError, match="one row per track"):
        conv.tracks_to_markers([1, 2], [[0.0, 0.0]], [[0.0, 0.0]], FRAME)


def test_detections_carry_which_orientations_were_left_unset():
    poses = conv.persons_to_pose_array([[1.0, 2.0, 0.0], [3.0, 4.0, 0.5]], FRAME)
    data = serialize_message(poses)
    result, stamp_ns = conv.detections_from_cdr(data, FRAME)
    assert result.ok and result.value.identity_orientation.tolist() == [True, False] and stamp_ns == 0
    np.testing.assert_allclose(result.value.poses, [[1.0, 2.0, 0.0], [3.0, 4.0, 0.5]])
    poses.poses[0].orientation.w = 2.0  # not normalised: not the identity, though its yaw is 0
    assert conv.detections_from_cdr(serialize_message(poses), FRAME)[0].value.identity_orientation.tolist() == [
        False, False]
    assert "corrupt PoseArray" in conv.detections_from_cdr(data[:-9], FRAME)[0].reason
    assert conv.detections_from_cdr(data, "odom")[0].reason.startswith("frame 'map' is not 'odom'")


# --- the parameter files ------------------------------------------------------------------------

@pytest.mark.parametrize("node", ["policy_node", "comfort_field_node", "perception_stub_node",
                                  "step_follower_node"])
def test_the_parameter_file_sets_every_declared_parameter_to_its_default(node):
    import importlib

    import yaml

    from rlslm_ros.testing.ros_testing import ROOT

    specs = importlib.import_module(f"rlslm_ros.nodes.{node}").PARAMS
    values = yaml.safe_load((ROOT / "config" / f"{node}.yaml").read_text())[node]["ros__parameters"]
    assert set(values) == {spec.name for spec in specs}  # no room_width_m, nothing undeclared
    for spec in specs:
        assert type(values[spec.name]) is type(spec.default) and values[spec.name] == spec.default, spec.name


def test_robot_person_gaps_at_the_nearest_recorded_times():
    from rlslm_ros.demo import gaps_at_nearest_times

    persons_t = np.array([0.0, 1.0, 2.0])
    crowds = [np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0], [5.0, 5.0, 0.0]]), np.zeros((0, 3))]
    robot_t = np.array([-5.0, 0.4, 0.6, 1.2, 2.0])
    robot_xy = np.array([[0.0, 3.0], [0.0, 0.5], [1.0, 0.25], [5.0, 5.5], [0.0, 0.0]])
    gaps = gaps_at_nearest_times(robot_t, robot_xy, persons_t, crowds)
    np.testing.assert_allclose(gaps, [3.0, 0.5, 0.25, 0.5, np.inf])
    assert np.all(np.isinf(gaps_at_nearest_times(robot_t, robot_xy, np.zeros(0), [])))
