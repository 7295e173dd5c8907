"""The main job (``make run``): the node suite end to end on the bundled defaults."""

import json

import pytest
from matplotlib.image import imread

from rlslm_ros.bag.bagio import bag_topics
from rlslm_ros.cli.demo import main as demo_main
from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path

pytestmark = pytest.mark.slow


def test_main_job_reaches_the_goal_politely_and_writes_its_run_folder(tmp_path):
    resource_path(DEFAULT_MODEL)  # the bundled model must ship: the demo runs it, not the fallback
    out = tmp_path / "run"
    assert demo_main(["--out", str(out), "--timeout-s", "90"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["goal_reached"] and metrics["success"]
    assert 0.44 <= metrics["step_goal_spacing_m"]["min"] <= metrics["step_goal_spacing_m"]["max"] <= 0.46
    # The bundled scene's person stands on the line facing across it: pass behind, keep clear.
    assert metrics["pass_side"] == ["behind"]
    assert metrics["min_distance_m"] >= 0.45
    # the room's walls came on /map; the driven steps and the recorded poses keep off them
    assert metrics["map_collisions"] == 0 and metrics["robot_poses_in_wall"] == 0
    # from the recorded robot poses and persons: never touching the person
    assert metrics["min_distance_recorded_m"] >= 0.45 and metrics["person_contacts"] == 0
    assert set(metrics["exit_codes"].values()) == {0}
    topics = bag_topics(out / "bag")
    for topic in ("/persons", "/robot_pose", "/goal_pose", "/step_goal", "/social_plan", "/social_costmap", "/map",
                  "/person_markers", "/stub_person_markers"):
        assert topic in topics, topic
    assert imread(out / "path.png").shape[0] > 300


def test_main_job_refuses_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit):
        demo_main(["--sigma", "x"])
    from rlslm_ros.cli.common import run_cli

    assert run_cli(demo_main, ["--sigma", "25", "--out", str(tmp_path / "r")]) == 1
    assert "--sigma must lie in [0, 24]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        demo_main(["--base", "tank"])
    assert run_cli(demo_main, ["--speed-mps", "0", "--out", str(tmp_path / "r")]) == 1
    assert "--speed-mps must lie in (0, 10]" in capsys.readouterr().err


def test_main_job_with_a_diff_drive_base_reaches_the_goal_within_limits_and_nearly_as_fast(tmp_path):
    """The follower drives a simulated diff-drive base: the goal is reached, never within 0.45 m of
    the person, cmd_vel within the limits, and no slower than 1.3x the teleporting robot at the
    same top speed (it does not stop at each waypoint), measured in the same run."""
    out = tmp_path / "diff_drive"
    assert demo_main(["--out", str(out), "--timeout-s", "90", "--base", "diff_drive"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["goal_reached"] and metrics["success"] and metrics["base"] == "diff_drive"
    assert metrics["min_distance_recorded_m"] >= 0.45 and metrics["person_contacts"] == 0
    assert metrics["map_collisions"] == 0 and metrics["robot_poses_in_wall"] == 0
    cmd_vel = metrics["cmd_vel"]
    assert cmd_vel["count"] > 50 and cmd_vel["within_limits"], cmd_vel
    assert set(metrics["exit_codes"].values()) == {0} and "step_follower_node" in metrics["exit_codes"]
    topics = bag_topics(out / "bag")
    assert topics["/cmd_vel"][0] == "geometry_msgs/msg/TwistStamped" and "/odom" in topics and "/step_arrival" in topics
    assert imread(out / "path.png").shape[0] > 300
    teleport = tmp_path / "teleport"
    assert demo_main(["--out", str(teleport), "--timeout-s", "90"]) == 0
    reference = json.loads((teleport / "metrics.json").read_text())
    assert metrics["time_to_goal_s"] <= 1.3 * reference["time_to_goal_s"], (metrics["time_to_goal_s"],
                                                                           reference["time_to_goal_s"])
