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
    assert set(metrics["exit_codes"].values()) == {0}
    topics = bag_topics(out / "bag")
    for topic in ("/persons", "/robot_pose", "/goal_pose", "/step_goal", "/social_plan", "/social_costmap"):
        assert topic in topics, topic
    assert imread(out / "path.png").shape[0] > 300
    log = (out / "logs" / "policy_node.log").read_text()
    assert "loaded the bundled model" in log and "goal reached" in log


def test_main_job_refuses_bad_arguments(tmp_path, capsys):
    with pytest.raises(SystemExit):
        demo_main(["--sigma", "x"])
    from rlslm_ros.cli.common import run_cli

    assert run_cli(demo_main, ["--sigma", "25", "--out", str(tmp_path / "r")]) == 1
    assert "--sigma must lie in [0, 24]" in capsys.readouterr().err
