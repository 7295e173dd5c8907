"""Faults. Each node killed and restarted in turn during a run; a persons
publisher that vanishes mid-run.

The nodes run as processes on a private ROS domain; this process plays the robot
(load_testing.RobotPlayer: /robot_pose at 10 Hz, each /step_goal reached after a travel pause)
and latches the goal on /goal_pose, so a restarted policy_node picks the run up again.
"""

import math
import signal
import time

import pytest
from std_msgs.msg import String

from rlslm_ros.core.scenario import load_scenario
from rlslm_ros.ros.qos import LATCHED_QOS
from rlslm_ros.testing.load_testing import (
    IDLE_RATE_HZ,
    ROBOT_LANE_GOALS,
    CostmapWatcher,
    PublisherReport,
    RobotPlayer,
    node_args,
    parse_log,
    publisher_args,
)
from rlslm_ros.testing.ros_testing import wait_until

INPUT_TIMEOUT_S = 1.0
WARN_THROTTLE_S = 1.0
# The log line's stamp is read after the throttle's clock; a descheduled process (tens of ms on
# this VM) shifts it, so gaps between logged warnings can look this much shorter (s). A broken
# throttle would show the 0.1 s period of the staleness check instead.
LOG_STAMP_JITTER_S = 0.1
TRAVEL_S = 0.3
# A step goal decided just before the input timeout may still be on its way this long after it (s).
STALE_MARGIN_S = 0.3
STARTUP_TIMEOUT_S = 60.0
RECOVERY_TIMEOUT_S = 60.0
STEP_TIMEOUT_S = 15.0
# Longer than any run here: the costmap is republished only on a change, so only the latched
# copy can reach a late subscriber.
KEEPALIVE_S = 300.0
STEPS_BETWEEN_FAULTS = 3
STEPS_WHILE_FIELD_DOWN = 2
PERSONS_DOWN_S = 3.5
LATE_SUBSCRIBER_WAIT_S = 5.0
COSTMAP_QUIET_S = 1.0
GOAL_TOLERANCE_M = 0.1
# Static persons: the costmap changes only when a node restarts. The start-goal diagonal is
# long enough (about 40 steps) for the three faults to fall inside the run.
SCENARIO_YAML = """\
name: fault_run
frame_id: map
room: {width_m: 15.0, height_m: 15.0}
start: [1.0, 1.0]
goal: [14.0, 14.0]
persons:
  - {x: 7.0, y: 8.0, yaw: 2.3562}
  - {x: 11.0, y: 9.5, yaw: 3.1416}
"""


def wall(t_mono):
    """A monotonic time as wall-clock time (the nodes' log stamps)."""
    return t_mono + time.time() - time.monotonic()


def warnings_after(log_text, fragment, wall0_s):
    return [line for line in parse_log(log_text)
            if line.level == "WARN" and fragment in line.message and line.wall_s >= wall0_s]


@pytest.mark.slow
def test_each_node_killed_and_restarted_in_turn_the_others_run_on_and_the_goal_is_reached(ros, tmp_path):
    procs, listener = ros
    scenario_file = tmp_path / "fault_run.yaml"
    scenario_file.write_text(SCENARIO_YAML)
    scenario = load_scenario(scenario_file)
    cmds = {
        "comfort_field_node": node_args("comfort_field_node", f"keepalive_s:={KEEPALIVE_S}"),
        "policy_node": node_args("policy_node", f"input_timeout_s:={INPUT_TIMEOUT_S}",
                                 f"warn_throttle_s:={WARN_THROTTLE_S}"),
        "perception_stub_node": node_args("perception_stub_node", f"scenario_file:={scenario_file}"),
    }
    running = {name: procs.start(name, cmd) for name, cmd in cmds.items()}
    logs = {name: name for name in cmds}  # the current log of each node
    watcher = CostmapWatcher(listener.node)
    listener.subscribe(String, "/policy_status", LATCHED_QOS)
    player = RobotPlayer(listener.node, scenario.start, [scenario.goal], travel_s=TRAVEL_S, cycle=False).start()

    def others_alive(down):
        return all(p.poll() is None for n, p in running.items() if n != down)

    def restart(name):
        logs[name] = f"{name}-restarted"
        running[name] = procs.start(logs[name], cmds[name])
        return time.monotonic()

    def steps_after(t):
        return [s for s in player.steps if s[0] > t]

    def context():
        return "\n".join(f"--- {n}:\n{procs.log(log)[-2000:]}" for n, log in logs.items())

    try:
        assert wait_until(lambda: len(player.steps) >= STEPS_BETWEEN_FAULTS and watcher.count() >= 1,
                          STARTUP_TIMEOUT_S), context()

        # 1. comfort_field_node crashes: the robot walks on; the restarted node latches a new costmap
        running["comfort_field_node"].kill()
        assert running["comfort_field_node"].wait(10.0) == -signal.SIGKILL
        t_kill = time.monotonic()
        assert wait_until(lambda: len(steps_after(t_kill)) >= STEPS_WHILE_FIELD_DOWN, STEP_TIMEOUT_S), context()
        assert others_alive("comfort_field_node"), context()
        t_restart = restart("comfort_field_node")
        assert wait_until(lambda: watcher.between(t_restart, math.inf), STARTUP_TIMEOUT_S), context()
        # Its first grids follow its inputs arriving (persons, then the latched goal); then it is quiet.
        assert wait_until(lambda: time.monotonic() - watcher.records[-1].t_recv_s >= COSTMAP_QUIET_S, STEP_TIMEOUT_S)
        fresh = watcher.records[-1]
        late = CostmapWatcher(listener.node)
        assert wait_until(lambda: late.count() >= 1, LATE_SUBSCRIBER_WAIT_S), "no latched costmap for a late subscriber"
        assert late.records[0].stamp_s == fresh.stamp_s  # the latched copy, not a new grid
        assert (late.records[0].width, late.records[0].height) == (312, 312)  # the room's map and walls

        # 2. policy_node crashes: no steps while it is down; the restarted node resumes the run
        t_recovered = time.monotonic()
        assert wait_until(lambda: len(steps_after(t_recovered)) >= STEPS_BETWEEN_FAULTS, STEP_TIMEOUT_S), context()
        running["policy_node"].kill()
        assert running["policy_node"].wait(10.0) == -signal.SIGKILL
        t_kill = time.monotonic()
        t_restart = restart("policy_node")
        assert wait_until(lambda: steps_after(t_restart), RECOVERY_TIMEOUT_S), context()
        assert others_alive("policy_node"), context()
        assert not [s for s in player.steps if t_kill + STALE_MARGIN_S < s[0] < t_restart]

        # 3. perception_stub_node stops (SIGINT): persons vanish; after input_timeout_s no step
        #    goals, even though the robot reaches its pending step; a warning; then it returns
        t_recovered = time.monotonic()
        assert wait_until(lambda: len(steps_after(t_recovered)) >= STEPS_BETWEEN_FAULTS, STEP_TIMEOUT_S), context()
        t_signal = time.monotonic()
        running["perception_stub_node"].send_signal(signal.SIGINT)
        assert running["perception_stub_node"].wait(10.0) == 0
        t_gone = time.monotonic()  # no persons after this
        time.sleep(PERSONS_DOWN_S)
        t_back = restart("perception_stub_node")
        stale_from = t_gone + INPUT_TIMEOUT_S + STALE_MARGIN_S
        assert not [s for s in player.steps if stale_from < s[0] < t_back], "step goals from stale persons"
        # The robot goes on reaching its steps until the persons go stale; the last time it
        # reaches one, during the outage, no step goal follows.
        last_arrival = max(t for t in player.arrivals if t < t_back)
        assert last_arrival > t_signal, "the robot did not reach a step during the outage"
        assert not [s for s in player.steps if last_arrival < s[0] < t_back], "a step goal answered stale input"
        assert warnings_after(procs.log(logs["policy_node"]), "no step goals: persons missing or older than",
                              wall(t_signal))
        assert wait_until(lambda: steps_after(t_back), RECOVERY_TIMEOUT_S), context()

        # 4. the run reaches the goal, with every node of the last generation still running
        assert player.done.wait(RECOVERY_TIMEOUT_S), context()
        assert wait_until(lambda: "goal_reached" in [m.data for m in listener.messages("/policy_status")], 5.0), \
            context()
        assert math.dist(player.pose[:2], scenario.goal) <= GOAL_TOLERANCE_M
        assert others_alive(None), context()
        assert player.nonfinite_steps == 0
        for log in logs.values():
            assert "Traceback" not in procs.log(log), procs.log(log)
    finally:
        player.stop()


@pytest.mark.slow
def test_a_persons_publisher_that_vanishes_stops_step_goals_with_throttled_warnings(ros, tmp_path):
    procs, listener = ros
    run_s, stale_s = 6.0, 5.0
    policy = procs.start("policy_node", node_args("policy_node", f"input_timeout_s:={INPUT_TIMEOUT_S}",
                                                   f"warn_throttle_s:={WARN_THROTTLE_S}"))
    field = procs.start("comfort_field_node", node_args("comfort_field_node", f"warn_throttle_s:={WARN_THROTTLE_S}"))
    player = RobotPlayer(listener.node, ROBOT_LANE_GOALS[0], ROBOT_LANE_GOALS[1:] + ROBOT_LANE_GOALS[:1]).start()
    epoch = time.monotonic()
    try:
        # The publisher starts once both nodes subscribe, publishes for run_s and exits by itself.
        publisher = procs.start("publisher", publisher_args(IDLE_RATE_HZ, run_s, epoch, tmp_path / "pub.json",
                                                            n_persons=10, wait_subscribers=2))
        assert publisher.wait(STARTUP_TIMEOUT_S + run_s) == 0, procs.log("publisher")
        report = PublisherReport.read(tmp_path / "pub.json")
        t_gone = report.base.t_last_s
        time.sleep(max(t_gone + stale_s - time.monotonic(), 0.0))
        t_end = time.monotonic()

        assert policy.poll() is None and field.poll() is None
        assert len([s for s in player.steps if s[0] <= t_gone]) >= STEPS_BETWEEN_FAULTS, procs.log("policy_node")
        # no step goal from stale data, though the robot reached its pending step after the timeout
        assert not [s for s in player.steps
                    if s[0] > t_gone + INPUT_TIMEOUT_S + STALE_MARGIN_S], procs.log("policy_node")
        assert [t for t in player.arrivals if t > t_gone + INPUT_TIMEOUT_S], "the robot never reached its step"

        # the warning repeats at most once per warn_throttle_s (the check runs at 10 Hz), counting
        # what it held back
        stale = warnings_after(procs.log("policy_node"), "no step goals: persons missing or older than", wall(t_gone))
        stale_window_s = t_end - (t_gone + INPUT_TIMEOUT_S)
        assert 2 <= len(stale) <= stale_window_s / WARN_THROTTLE_S + 1, procs.log("policy_node")
        gaps = [b.wall_s - a.wall_s for a, b in zip(stale, stale[1:], strict=False)]
        assert min(gaps) >= WARN_THROTTLE_S - LOG_STAMP_JITTER_S, gaps
        assert all("similar in the last" in line.message for line in stale[1:]), [line.message for line in stale]
        # comfort_field_node keeps the last persons and says so, throttled too
        old = warnings_after(procs.log("comfort_field_node"), "the costmap shows the last known persons", wall(t_gone))
        assert 1 <= len(old) <= stale_window_s / WARN_THROTTLE_S + 1, procs.log("comfort_field_node")

        # a publisher that comes back brings the step goals back
        t_back = time.monotonic()
        procs.start("publisher-back", publisher_args(IDLE_RATE_HZ, 20.0, epoch, tmp_path / "back.json", n_persons=10))
        assert wait_until(lambda: [s for s in player.steps if s[0] > t_back], STEP_TIMEOUT_S), procs.log("policy_node")
    finally:
        player.stop()
