"""The inputs policy_node and comfort_field_node share: the map and the tracked persons.

- ``map`` (nav_msgs/OccupancyGrid, reliable + transient_local, depth 1: the map_server
  convention). A message is read by :func:`rlslm_ros.ros.conversions.map_from_msg` (a bad one is
  refused with its one-line reason and the map in use stays), then prepared off the executor
  thread and swapped in whole (:class:`rlslm_ros.node_logic.map_updates.MapUpdates`); the node
  takes it at its next callback and uses it from its next decision. Without a map the world is
  unbounded free space. The same map sent again is not prepared again.
- ``persons`` (geometry_msgs/PoseArray of detections, no ids, no velocities), read raw (CDR) with
  sensor-data QoS (best effort, keep last 5), so best-effort and reliable publishers both get
  through. Each accepted frame goes through a
  :class:`~rlslm_ros.node_logic.person_tracks.PersonTracks`; its warnings are logged throttled,
  one key per kind. Detections in the fixed frame are used as they are; detections in the robot's
  own frame (``robot_frame``) are placed in the fixed frame with the robot pose at their stamp,
  interpolated in a short history of ``robot_pose``
  (:class:`~rlslm_ros.node_logic.pose_history.PoseHistory`); without a robot pose within
  ``robot_frame_max_gap_s`` of the stamp the frame is skipped with that reason. Any other frame
  is skipped with a reason (there is no TF).

:data:`TRACKING_PARAMS`, :data:`MAP_PARAMS` and :data:`ROBOT_FRAME_PARAMS` are the parameter rows
both nodes declare.
"""

from __future__ import annotations

import re
import time
from typing import Any

from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid

from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.people.tracking import TrackerParams
from rlslm_ros.core.world import MAX_MAP_CELLS, StaticMap
from rlslm_ros.node_logic.map_updates import MapUpdates, describe_map
from rlslm_ros.node_logic.person_tracks import DEFAULT_STANDING_MAX_MPS, DETECTION_YAW_MODES, PersonTracks
from rlslm_ros.node_logic.pose_history import HISTORY_S, PoseHistory, robot_to_map
from rlslm_ros.ros import conversions as conv
from rlslm_ros.ros.node_params import NodeStartupError, ParamSpec
from rlslm_ros.ros.qos import MAP_QOS, SENSOR_QOS

__all__ = ["TRACKING_PARAMS", "MAP_PARAMS", "ROBOT_FRAME_PARAMS", "TRACKING_PARAM_NAMES", "SharedInputs",
           "tracker_params"]

TASK = TaskParams()
_TRACKER = TrackerParams()

TRACKING_PARAMS = (
    ParamSpec("detection_yaw", "auto",
              "which detections carry a person's orientation: pose (all), velocity (none: face the motion), "
              "auto (all but the identity quaternion)", choices=DETECTION_YAW_MODES),
    ParamSpec("track_max_coast_s", _TRACKER.max_coast_s,
              "a track without detections coasts at constant velocity this long, then ends (s)", low=0.01, high=60.0),
    ParamSpec("track_gate_m", _TRACKER.gate_m, "a detection farther than this from a track's prediction is not its (m)",
              low=0.01, high=100.0),
    ParamSpec("track_max_speed_mps", _TRACKER.max_speed_mps,
              "no track is faster; a detection implying more starts a new track (m/s)", low=0.1, high=50.0),
    ParamSpec("track_confirm_hits", _TRACKER.confirm_hits, "detections that confirm a new track (frames)",
              low=1, high=100),
    ParamSpec("track_standing_max_mps", DEFAULT_STANDING_MAX_MPS,
              "a slower track counts as standing (detector noise moves standing tracks) (m/s)", low=0.0, high=3.0),
)
TRACKING_PARAM_NAMES = {spec.name for spec in TRACKING_PARAMS}
MAP_PARAMS = (
    ParamSpec("max_map_cells", MAX_MAP_CELLS, "map messages with more cells (width x height) are refused",
              low=1, high=MAX_MAP_CELLS),
)
ROBOT_FRAME_PARAMS = (
    ParamSpec("robot_frame", "base_link", "persons in this frame are placed in frame_id with the robot pose at "
              "their stamp", read_only=True),
    ParamSpec("robot_frame_max_gap_s", 0.25, "persons in robot_frame need a robot_pose this close to their stamp (s)",
              low=0.001, high=HISTORY_S),
)
# Numbers in a warning, replaced to group warnings of one kind under one throttle key.
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def tracker_params(values: dict[str, Any], max_detections: int) -> TrackerParams:
    """The tracker's constants from the node's parameter values; the others are
    :class:`~rlslm_ros.core.people.tracking.TrackerParams`' defaults (a track faces its velocity
    above 0.3 m/s when no orientation is detected, detections closer than 0.15 m are one person,
    at most 500 tracks).

    :param values: the node's parameters (``TRACKING_PARAMS`` among them)
    :param max_detections: frames with more detections keep their first this-many
    """
    return TrackerParams(
        max_coast_s=values["track_max_coast_s"],
        gate_m=values["track_gate_m"],
        max_speed_mps=values["track_max_speed_mps"],
        confirm_hits=values["track_confirm_hits"],
        max_detections=max(int(max_detections), 1),
    )


class SharedInputs:
    """Map and persons handling for a node logic class (a :class:`~rlslm_ros.ros.lifecycle.NodeIO`
    with ``params``, ``frame_id``, ``stamps`` and ``_warn``); see the module docstring."""

    world: StaticMap | None
    people: PersonTracks
    maps: MapUpdates | None
    persons_time: float

    def _init_inputs(self) -> None:
        """At declaration: the tracker from the parameters, no map."""
        self.people = PersonTracks(tracker_params(self.params, self.params["max_persons"]),
                                   self.params["detection_yaw"],
                                   standing_max_mps=self.params["track_standing_max_mps"])
        self.world = None
        self.maps = None
        self.persons_time = -float("inf")
        self.robot_poses = PoseHistory(self.params["robot_frame_max_gap_s"])

    def _start_inputs(self) -> None:
        """At configure: a fresh tracker and the map preparation thread.

        :raises NodeStartupError: when ``robot_frame`` is the fixed frame
        """
        if conv.normalise_frame(self.params["robot_frame"]) == conv.normalise_frame(self.params["frame_id"]):
            raise NodeStartupError(f"robot_frame {self.params['robot_frame']!r} must differ from frame_id "
                                   f"{self.params['frame_id']!r}")
        self.people.reset()
        self.robot_poses.clear()
        self.world = None
        self.persons_time = -float("inf")
        self.maps = MapUpdates(TASK.robot_radius_m,
                               on_error=lambda exc: self._warn("map", f"map not used: preparing it failed: {exc}"))

    def _stop_inputs(self) -> None:
        """At cleanup: inputs from before are not trusted after it (a latched map comes again)."""
        if self.maps is not None:
            self.maps.close()
            self.maps = None
        self.world = None
        self.people.reset()
        self.robot_poses.clear()
        self.persons_time = -float("inf")

    def _subscribe_inputs(self, on_persons) -> None:
        """Subscribe ``map`` and ``persons`` (raw CDR bytes to ``on_persons``)."""
        self._own(self.create_subscription(OccupancyGrid, "map", self._on_map, MAP_QOS))
        self._own(self.create_subscription(PoseArray, "persons", on_persons, SENSOR_QOS, raw=True))

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _record_robot_pose(self, stamp_ns: int, pose: tuple[float, float, float]) -> None:
        """Keep an accepted robot pose for placing detections made in the robot's frame.

        :param stamp_ns: its header stamp (ns); 0 (unset) means now, in the node's clock
        :param pose: x (m), y (m), yaw (rad) in the fixed frame
        """
        self.robot_poses.max_gap_s = self.params["robot_frame_max_gap_s"]
        self.robot_poses.add(stamp_ns or self._now_ns(), *pose)

    def _reconfigure_tracking(self, names: set[str]) -> None:
        """Apply changed tracking parameters: the tracks restart."""
        if names & (TRACKING_PARAM_NAMES | {"max_persons"}):
            self.people.reconfigure(tracker_params(self.params, self.params["max_persons"]),
                                    self.params["detection_yaw"], self.params["track_standing_max_mps"])
            self.get_logger().info("tracking parameters changed: tracks restarted")

    # --- persons ------------------------------------------------------------------------------

    def _read_persons(self, data: bytes) -> bool:
        """Decode and track one ``persons`` frame; False when it was skipped (warned)."""
        robot_frame = conv.normalise_frame(self.params["robot_frame"])
        result, stamp_ns = conv.detections_from_cdr(data, self.frame_id, self.params["max_persons"], robot_frame)
        if not result.ok:
            self._warn("persons", f"persons skipped: {result.reason}")
            return False
        poses = result.value.poses
        if result.value.frame_id == robot_frame:
            robot, reason = self.robot_poses.at(stamp_ns or self._now_ns())
            if robot is None:
                self._warn("persons_robot_frame", f"persons in {robot_frame!r} skipped: {reason}")
                return False
            poses = robot_to_map(poses, robot)
        self._check_stamp("persons", stamp_ns)
        now = time.monotonic()
        for warning in self.people.update(poses, result.value.identity_orientation, stamp_ns, now):
            self._warn("tracking:" + _NUMBER.sub("#", warning), f"persons tracking: {warning}")
        self.persons_time = now
        return True

    # --- the map ------------------------------------------------------------------------------

    def _on_map(self, msg: OccupancyGrid) -> None:
        result = conv.map_from_msg(msg, self.frame_id, self.params["max_map_cells"], StaticMap.from_occupancy_grid)
        reason = result.reason
        if result.ok and bool(result.value.blocked.all()):
            # Nothing to navigate in (a SLAM map before its first scan is all unknown), and the
            # clearance of a map without a free cell is not a number.
            reason = "no free cell: every cell is occupied or unknown"
        if reason is not None:
            kept = "the previous map stays" if self.world is not None else "no map in use (free space)"
            self._warn("map:" + _NUMBER.sub("#", reason), f"map refused: {reason}; {kept}")
            return
        if self.maps is not None and self.maps.submit(result.value, self.world, self._goal_for_map()):
            self.get_logger().info(f"map received: {describe_map(result.value)}; preparing it")

    def _goal_for_map(self) -> Any:
        """The goal whose distance field a new map should have ready (override)."""
        return None

    def _take_map(self) -> StaticMap | None:
        """A new map ready to be used, or None (call from the executor thread)."""
        return None if self.maps is None else self.maps.take()
