"""policy_node: publishes the next ``step_goal`` and the predicted ``social_plan``.

Tracks ``persons``, ``robot_pose``, ``goal_pose`` and ``map``. A new step goal goes out once the
robot has reached the previous one within ``step_tolerance_m``, or when the goal, the persons or
the map change (see :mod:`rlslm_ros.node_logic.stepper`). A follower announces on
``step_arrival`` (PoseStamped) the step goal the robot is about to reach; the step then counts as
reached, so the next one goes out while the base is still moving. The policy's move is a full 0.45 m
step, a half step (0.225 m) or a stay; each goes out as a step goal oriented along the step, a
stay as a step goal at the robot's own position, oriented as the robot, which counts as reached
after one step duration (0.45 s). With each step goal it publishes ``social_plan``: the policy
rolled forward from the step's origin to the goal, the persons walking on at their tracked
velocities, smoothed as in the paper. Within ``goal_tolerance_m`` of the goal it stops. Persons
or robot pose older than ``input_timeout_s`` (or never received) stop all output with a
throttled warning.

``persons`` are detections (geometry_msgs/PoseArray, sensor-data QoS: best-effort publishers get
through): a tracker (``track_*`` parameters, ``detection_yaw``) gives them ids and velocities, and
the policy decides with the tracked persons, velocities included. A person who is not detected
for a moment is coasted for up to ``track_max_coast_s``. ``person_markers``
(visualization_msgs/MarkerArray) shows the tracks for RViz: a cylinder per person, an arrow for
its velocity and its id; markers of ended tracks are deleted.

``map`` (nav_msgs/OccupancyGrid, reliable + transient_local) is the static map. A new map
replaces the old one whole, prepared off the executor thread, from the next decision on (the
pending step is re-chosen); a bad one (another frame, more than ``max_map_cells`` cells, a data
length that is not width x height, a NaN origin, a zero resolution, ...) is refused with the
reason and the old one stays. Without a map the world is unbounded free space.

``policy_status`` (std_msgs/String, latched) says what it is doing: ``idle`` (no goal),
``waiting`` (inputs missing or stale), ``stepping``, ``holding`` (a person on the goal) or
``goal_reached``. Scripts and tests wait on it, not on the log.

Hostile input (docs/robustness.md): a malformed message is skipped with a throttled warning; a
goal inside a wall, closer to one than the robot's radius (0.3 m), that no path reaches from
the robot, or where the robot would touch a person, is refused with the reason (the previous
goal stays); a new map on which the current goal is no longer valid drops the goal; while a
person stands on the accepted goal no step goal goes out; a robot pose touching a person or in
a wall is used, with a throttled warning.

``model_path``: '' runs the greedy SLM lookahead policy; the default names the bundled model and
falls back to the greedy policy with a warning while that file does not exist; any other path
must load, or the node exits at start-up with a one-line error and code 1.

``policy_node --lifecycle`` runs it as a managed node: the model loads at ``configure`` (a bad
``model_path`` fails the transition with the one-line reason logged); once configured it
tracks its inputs, but it decides and publishes only while active.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from rlslm_ros.core.features import SIGMA_MAX
from rlslm_ros.core.generalist import PolicyLoadError, load_policy
from rlslm_ros.core.lookahead import GreedySLMPolicy
from rlslm_ros.core.params import DEFAULT_SIGMA, PAPER_SIGMA, SLMParams, TaskParams
from rlslm_ros.core.policy import Policy, StepPolicy
from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path
from rlslm_ros.node_logic import input_checks as checks
from rlslm_ros.node_logic.latest_worker import LatestWorker
from rlslm_ros.node_logic.map_updates import describe_map
from rlslm_ros.node_logic.stamp_monitor import StampMonitor, stamp_to_ns
from rlslm_ros.node_logic.stepper import StepEvent, StepKind, StepTracker
from rlslm_ros.node_logic.throttle import Throttle
from rlslm_ros.nodes.inputs import MAP_PARAMS, ROBOT_FRAME_PARAMS, TRACKING_PARAMS, SharedInputs
from rlslm_ros.ros import conversions as conv
from rlslm_ros.ros.lifecycle import ManagedNodeMixin, NodeIO
from rlslm_ros.ros.node_params import NodeStartupError, ParamSpec, declare_parameters, run_node
from rlslm_ros.ros.qos import LATCHED_QOS, LATEST_ONLY_QOS, STREAM_QOS, subscribe_goal

NODE_NAME = "policy_node"
VARIANTS = ("full", "wo_hrsc", "wo_hisc", "wo_cac")
TASK = TaskParams()

PARAMS = (
    ParamSpec("model_path", DEFAULT_MODEL, "A2C model zip; '' for the greedy SLM policy", read_only=True),
    ParamSpec("sigma", DEFAULT_SIGMA,
              "weight of social comfort against path length (the bundled generalist is trained on [0, 24]; "
              f"the paper's nominal value is {PAPER_SIGMA:g})",
              low=0.0, high=SIGMA_MAX),
    ParamSpec("goal_tolerance_m", 0.1, "the goal is reached within this distance (m)", low=0.001, high=10.0),
    ParamSpec("step_tolerance_m", 0.05, "a step goal is reached within this distance (m)",
              low=0.001, high=TASK.step_length_m),
    ParamSpec("input_timeout_s", 1.0, "persons and robot_pose older than this are stale (s)", low=0.01, high=3600.0),
    ParamSpec("frame_id", "map", "the fixed frame; inputs in another frame are skipped", read_only=True),
    ParamSpec("lookahead_steps", 2, "greedy policy lookahead depth (steps)", low=1, high=3),
    ParamSpec("plan_max_steps", 200, "step limit of the predicted social_plan", low=1, high=TASK.max_steps),
    ParamSpec("slm_variant", "full", "SLM variant of the greedy policy", choices=VARIANTS),
    ParamSpec("max_persons", 10000, "persons messages with more poses are skipped", low=0, high=1_000_000),
    ParamSpec("person_change_m", 0.05, "persons moving farther than this re-choose the pending step (m)",
              low=0.0, high=100.0),
    ParamSpec("summary_period_s", 10.0, "period of the info summary of decision times (s)", low=0.1, high=3600.0),
    ParamSpec("check_rate_hz", 10.0, "rate of the input-staleness check, of stays ending and of person_markers (Hz)",
              low=0.1, high=1000.0),
    ParamSpec("warn_throttle_s", 2.0, "minimum time between repeated warnings of one kind (s)", low=0.0, high=3600.0),
    *MAP_PARAMS,
    *TRACKING_PARAMS,
    *ROBOT_FRAME_PARAMS,
)
# Parameters whose change rebuilds the step policy.
STEP_POLICY_PARAMS = {"lookahead_steps", "slm_variant"}
# The values of policy_status (std_msgs/String, latched): what the node is doing now.
STATUS_IDLE = "idle"                  # no goal yet
STATUS_WAITING = "waiting"            # a goal, but persons or robot_pose missing or stale
STATUS_STEPPING = "stepping"          # publishing step goals toward the goal
STATUS_HOLDING = "holding"            # a person stands on the goal
STATUS_GOAL_REACHED = "goal_reached"  # arrived; no step goals until a new goal
STATUSES = (STATUS_IDLE, STATUS_WAITING, STATUS_STEPPING, STATUS_HOLDING, STATUS_GOAL_REACHED)


class PolicyLogic(SharedInputs, NodeIO):
    """The policy node's logic, shared by the plain and the managed node (see the module docstring)."""

    def _declare(self) -> None:
        self.params = declare_parameters(self, PARAMS, managed=isinstance(self, LifecycleNode),
                                         locked=lambda: self.configured)
        self.add_post_set_parameters_callback(self._on_params_set)
        self.frame_id = self.params["frame_id"]
        self.throttle = Throttle(self.params["warn_throttle_s"])
        self.stamps = StampMonitor()
        self.model_policy: Policy | None = None
        self.tracker: StepTracker | None = None
        self.planner: LatestWorker | None = None
        self.timer = None
        self._init_inputs()

    def _configure(self) -> None:
        self.frame_id = self.params["frame_id"]  # read-only parameters are re-read at each configure
        self.model_policy = self._load_model(self.params["model_path"])
        self._start_inputs()
        self.tracker = StepTracker(
            self._policy(),
            TASK,
            step_tolerance_m=self.params["step_tolerance_m"],
            goal_tolerance_m=self.params["goal_tolerance_m"],
            person_change_m=self.params["person_change_m"],
        )
        self._check_sigma()
        warm_s = self.tracker.policy.warm_up()
        self.get_logger().info(f"compiled kernels ready in {warm_s:.1f} s")
        self.robot_time = -math.inf
        self.steps_published = 0
        self.decision_times_s: list[float] = []
        self.last_summary = time.monotonic()
        self.marker_ids: set[int] = set()

    def _create_io(self) -> None:
        self.step_pub = self._publisher(PoseStamped, "step_goal", STREAM_QOS)
        self.status_pub = self._publisher(String, "policy_status", LATCHED_QOS)
        self.status = ""
        self.plan_pub = self._publisher(Path, "social_plan", STREAM_QOS)
        self.markers_pub = self._publisher(MarkerArray, "person_markers", STREAM_QOS)
        # /social_plan is computed off the executor thread, so a step goal never waits for it.
        self.planner = LatestWorker(self._compute_plan, on_error=lambda exc: self._warn("plan", f"plan failed: {exc}"),
                                    name="social-plan")
        self._subscribe_inputs(self._on_persons)
        self._own(self.create_subscription(PoseStamped, "robot_pose", self._on_robot, LATEST_ONLY_QOS))
        self._own(self.create_subscription(PoseStamped, "step_arrival", self._on_arrival, LATEST_ONLY_QOS))
        for sub in subscribe_goal(self, "goal_pose", self._on_goal):
            self._own(sub)
        self.timer = self._own(self.create_timer(1.0 / self.params["check_rate_hz"], self._check_inputs))

    def _release(self) -> None:
        if self.planner is not None:
            self.planner.close()
            self.planner = None
        self._stop_inputs()
        self.model_policy = None
        self.tracker = None
        self.timer = None

    # --- set-up ---------------------------------------------------------------------------

    def _check_sigma(self) -> None:
        """Warn when sigma exceeds what the loaded model was trained on (it acts as that maximum)."""
        trained = float(getattr(self.model_policy, "max_sigma", math.inf))
        if self.params["sigma"] > trained:
            self.get_logger().warning(f"sigma {self.params['sigma']:g} is above the {trained:g} this model was "
                                      f"trained on; it acts as sigma {trained:g}")

    def _load_model(self, model_path: str) -> Policy | None:
        """The model's policy, or None for the greedy policy."""
        if model_path == "":
            self.get_logger().info("model_path is '': using the greedy SLM policy")
            return None
        if model_path == DEFAULT_MODEL:
            try:
                path = resource_path(DEFAULT_MODEL)
                policy = load_policy(path)
            except (FileNotFoundError, PolicyLoadError) as exc:
                self.get_logger().warning(f"bundled model unavailable ({exc}); falling back to the greedy SLM policy")
                return None
            self.get_logger().info(f"loaded the bundled model {path}")
            return policy
        try:
            policy = load_policy(model_path)
        except (FileNotFoundError, PolicyLoadError) as exc:
            raise NodeStartupError(f"model_path: {exc}") from None
        self.get_logger().info(f"loaded model {model_path}")
        return policy

    def _policy(self) -> StepPolicy:
        """The step policy over the loaded model, or over the greedy lookahead without one, on the map in use."""
        p = self.params
        acting = self.model_policy if self.model_policy is not None else GreedySLMPolicy(
            task=TASK, slm=SLMParams.variant(p["slm_variant"]), horizon=p["lookahead_steps"])
        return StepPolicy(acting, world=self.world, task=TASK)

    def _on_params_set(self, params) -> None:
        for p in params:
            if p.name in self.params:
                self.params[p.name] = float(p.value) if isinstance(self.params[p.name], float) else p.value
        self.throttle.period_s = self.params["warn_throttle_s"]
        names = {p.name for p in params}
        self._reconfigure_tracking(names)
        if self.tracker is None:
            return  # not configured yet: the values apply at configure
        if "sigma" in names:
            self._check_sigma()
        if names & STEP_POLICY_PARAMS:
            self.tracker.policy = self._policy()
        self.tracker.step_tolerance_m = self.params["step_tolerance_m"]
        self.tracker.goal_tolerance_m = self.params["goal_tolerance_m"]
        self.tracker.person_change_m = self.params["person_change_m"]
        if "check_rate_hz" in names and self.timer is not None:
            self._entities.remove(self.timer)
            self.destroy_timer(self.timer)
            self.timer = self._own(self.create_timer(1.0 / self.params["check_rate_hz"], self._check_inputs))

    # --- inputs ---------------------------------------------------------------------------

    def _warn(self, key: str, message: str) -> None:
        text = self.throttle(key, message)
        if text is not None:
            self.get_logger().warning(text)

    def _check_stamp(self, topic: str, stamp_ns: int) -> None:
        """Warn (throttled) when a topic's header stamp (ns) jumps; the message is still used."""
        jump = self.stamps.check(topic, stamp_ns)
        if jump is not None:
            self._warn(f"stamp_{topic}", f"{jump}; message still used (staleness goes by receive time)")

    def _refresh_persons(self) -> None:
        """The tracked persons, predicted to now, for the next decision."""
        if self.people.has_frames:
            self.tracker.set_persons(self.people.persons_at(time.monotonic()))

    def _on_persons(self, data: bytes) -> None:
        """``persons`` arrives raw (CDR bytes): decoding into numpy skips building rclpy objects."""
        t_in = time.perf_counter()
        if not self._read_persons(data):
            return
        self._refresh_persons()
        self._decide(t_in)

    def _on_robot(self, msg: PoseStamped) -> None:
        t_in = time.perf_counter()
        result = conv.pose_from_stamped(msg, self.frame_id)
        if not result.ok:
            self._warn("robot_pose", f"robot_pose skipped: {result.reason}")
            return
        stamp_ns = stamp_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._check_stamp("robot_pose", stamp_ns)
        self._record_robot_pose(stamp_ns, result.value)
        self.robot_time = time.monotonic()
        self.tracker.set_robot(*result.value)
        self._refresh_persons()
        # Kept, but worth a warning: a localisation glitch, or someone walking into the robot.
        xy = result.value[:2]
        for key, warning in (("robot_on_person", checks.robot_on_person_reason(xy, self.tracker.persons)),
                             ("robot_in_wall", checks.robot_in_wall_reason(xy, self.world))):
            if warning is not None:
                self._warn(key, warning)
        self._decide(t_in)

    def _on_arrival(self, msg: PoseStamped) -> None:
        """The follower is about to reach a step goal: chain on from it now."""
        t_in = time.perf_counter()
        result = conv.pose_from_stamped(msg, self.frame_id)
        if not result.ok:
            self._warn("step_arrival", f"step_arrival skipped: {result.reason}")
            return
        if self.tracker.arrive(*result.value[:2]):
            self._refresh_persons()
            self._decide(t_in)

    def _robot_xy(self) -> tuple[float, float] | None:
        robot = self.tracker.robot
        return None if robot is None else (robot[0], robot[1])

    def _on_goal(self, msg: PoseStamped) -> None:
        t_in = time.perf_counter()
        result = conv.pose_from_stamped(msg, self.frame_id)
        if not result.ok:
            self._warn("goal_pose", f"goal_pose skipped: {result.reason}")
            return
        self._use_new_map()
        x, y, _ = result.value
        if self.tracker.goal_xy is not None and np.allclose((x, y), self.tracker.goal_xy, atol=1e-6):
            return  # the same goal again (both goal readers deliver a latched goal)
        refusal = checks.goal_refusal_reason((x, y), self.tracker.persons, self.world, self._robot_xy())
        if refusal is not None:  # the previous goal, if any, stays
            self._warn("goal_refused", f"goal ({x:.2f}, {y:.2f}) refused: {refusal}")
            return
        if self.tracker.set_goal(x, y):
            self.get_logger().info(f"new goal ({x:.2f}, {y:.2f})")
            self._decide(t_in)

    def _goal_for_map(self):
        return None if self.tracker is None else self.tracker.goal_xy

    def _use_new_map(self) -> None:
        """Swap in a map that finished preparing: the pending step is re-chosen on it, and a goal
        it makes invalid is dropped."""
        world = self._take_map()
        if world is None or self.tracker is None:
            return
        self.world = world
        self.tracker.policy = self.tracker.policy.with_world(world)
        self.tracker.rechoose()
        self.get_logger().info(f"map in use: {describe_map(world)}")
        goal = self.tracker.goal_xy
        if goal is None or self.tracker.goal_reached:
            return
        reason = checks.goal_refusal_reason(goal, None, world, self._robot_xy())
        if reason is not None:
            self.tracker.clear_goal()
            self._set_status(STATUS_IDLE)
            self._warn("goal_dropped", f"goal ({goal[0]:.2f}, {goal[1]:.2f}) dropped: on the new map it is {reason}; "
                                       "no step goals until a new goal")

    # --- decisions ------------------------------------------------------------------------

    def _stale_reason(self) -> str | None:
        now, timeout = time.monotonic(), self.params["input_timeout_s"]
        missing = [name for name, t in (("persons", self.persons_time), ("robot_pose", self.robot_time))
                   if now - t > timeout]
        if self.tracker.goal_xy is None:
            missing.append("goal_pose")
        if missing:
            return f"no step goals: {', '.join(missing)} missing or older than {timeout} s"
        if not self.people.ready:
            return (f"no step goals: persons tracks starting ({self.params['track_confirm_hits']} frames confirm a "
                    "person)")
        return None

    def _set_status(self, status: str) -> None:
        """Publish ``policy_status`` when it changes (latched, so a late subscriber gets it too)."""
        if status != self.status and self.active:
            self.status = status
            self.status_pub.publish(String(data=status))

    def _on_activated(self) -> None:
        self.status = ""
        self._set_status(STATUS_IDLE if self.tracker.goal_xy is None else STATUS_WAITING)

    def _check_inputs(self) -> None:
        if not self.active:
            return
        self._use_new_map()
        self._publish_markers()
        if self.tracker.goal_reached:
            return
        reason = self._stale_reason()
        if reason is not None:
            self._set_status(STATUS_IDLE if self.tracker.goal_xy is None else STATUS_WAITING)
            if self.people.ready or "missing" in reason:
                self._warn("stale", reason)
            return
        if self.tracker.stay_due:
            self._refresh_persons()
            self._decide(time.perf_counter())

    def _decide(self, t_in: float) -> None:
        """Publish what the tracker decides; ``t_in`` is when the triggering message arrived."""
        if not self.active:
            return  # an inactive managed node tracks its inputs but decides nothing
        self._use_new_map()
        if self._stale_reason() is not None:
            return  # the timer warns, throttled
        outcome = self.tracker.update(self.params["sigma"])
        if outcome.event is StepEvent.GOAL_REACHED:
            self._set_status(STATUS_GOAL_REACHED)
            rx, ry, _ = self.tracker.robot
            self.get_logger().info(
                f"goal reached: robot at ({rx:.2f}, {ry:.2f}) after {self.steps_published} step goal(s); "
                "no more step goals until a new goal"
            )
            return
        if outcome.event is StepEvent.HOLD:
            self._set_status(STATUS_HOLDING)
            self._warn("goal_blocked", f"no step goals: {outcome.reason}; holding until the person leaves")
            return
        if outcome.event is not StepEvent.STEP:
            return
        x, y, yaw = outcome.step
        self._set_status(STATUS_STEPPING)
        stamp = self.get_clock().now().to_msg()
        self.step_pub.publish(conv.pose_to_stamped(x, y, yaw, self.frame_id, stamp))
        self.steps_published += 1
        decision_s = time.perf_counter() - t_in
        self.decision_times_s.append(decision_s)
        kind = "" if outcome.kind in (StepKind.FULL, None) else f" ({outcome.kind.value})"
        self.get_logger().debug(f"step decision {decision_s * 1e3:.2f} ms{kind}")
        self._summarise()
        # The plan comes after the step goal so its cost does not add to the step latency.
        self._publish_plan(stamp)

    def _summarise(self) -> None:
        now = time.monotonic()
        if now - self.last_summary < self.params["summary_period_s"] or not self.decision_times_s:
            return
        times = np.array(self.decision_times_s) * 1e3
        self.get_logger().info(
            f"{len(times)} step goals in {now - self.last_summary:.1f} s: "
            f"decision p50 {np.percentile(times, 50):.2f} ms, "
            f"max {times.max():.2f} ms"
        )
        self.decision_times_s.clear()
        self.last_summary = now

    def _publish_markers(self) -> None:
        """The tracks on ``person_markers``; the markers of tracks that ended are deleted."""
        tracks = self.people.tracks_at(time.monotonic())
        ids = {int(i) for i in tracks.ids}
        gone = sorted(self.marker_ids - ids)
        if not ids and not gone:
            return
        self.markers_pub.publish(conv.tracks_to_markers(tracks.ids, tracks.xy_m, tracks.velocity_mps, self.frame_id,
                                                        self.get_clock().now().to_msg(), gone,
                                                        TASK.person_radius_m))
        self.marker_ids = ids

    def _publish_plan(self, stamp) -> None:
        """Hand the plan for the current state to the background worker (newest state wins)."""
        tracker = self.tracker
        if self.planner is None:
            return
        assert tracker.origin is not None and tracker.goal_xy is not None and tracker.persons is not None
        ox, oy, oyaw = tracker.origin
        self.planner.submit((tracker.policy, np.array([ox, oy]), oyaw, np.array(tracker.goal_xy),
                             np.array(tracker.persons), self.params["sigma"], self.params["plan_max_steps"], stamp))

    def _compute_plan(self, job) -> None:
        policy, origin, yaw, goal, persons, sigma, max_steps, stamp = job
        path = policy.predicted_path(origin, yaw, goal, persons, sigma, max_steps)
        if self.active and np.all(np.isfinite(path)):
            self.plan_pub.publish(conv.path_to_msg(path, self.frame_id, stamp))

    def destroy_node(self) -> None:
        self._release()
        super().destroy_node()


class PolicyNode(PolicyLogic, Node):
    """The plain node: configured and active from the start."""

    def __init__(self, **node_kwargs: Any) -> None:
        """:param node_kwargs: passed to rclpy ``Node`` (e.g. ``context``, ``parameter_overrides``)"""
        super().__init__(NODE_NAME, **node_kwargs)
        self._start_plain()


class PolicyLifecycleNode(ManagedNodeMixin, PolicyLogic, LifecycleNode):
    """The managed node (``--lifecycle``): parameters at construction, the model at configure,
    step goals and plans only while active."""

    def __init__(self, **node_kwargs: Any) -> None:
        """:param node_kwargs: passed to rclpy ``LifecycleNode``"""
        super().__init__(NODE_NAME, **node_kwargs)
        self._declare()


# The plan thread holds the GIL in slices of this length (s); short slices keep the step
# callback's wait for the interpreter well under a millisecond.
GIL_SWITCH_INTERVAL_S = 0.0005


def main(args: list[str] | None = None) -> int:
    """Entry point: ``policy_node [--lifecycle] [--ros-args ...]``."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    return run_node(PolicyNode, NODE_NAME, args, managed_factory=PolicyLifecycleNode,
                    description=__doc__.split("\n\n")[0])


def entry() -> None:
    """Console entry point."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
