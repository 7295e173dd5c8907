"""rlslm-rollout with the bundled generalist: the default when no --model is given."""

import json

import numpy as np

from rlslm_ros.cli.common import run_cli
from rlslm_ros.cli.rollout import main
from rlslm_ros.core.resources import default_scenario_path
from rlslm_ros.core.scenario import load_scenario


def test_default_rollout_uses_the_bundled_generalist(tmp_path, capsys):
    scene = load_scenario(default_scenario_path())
    for sigma in ("0", "2", "24"):
        out = tmp_path / f"traj{sigma}.json"
        assert main(["--sigma", sigma, "--out", str(out)]) == 0
        body = json.loads(out.read_text())
        assert body["success"] and body["reason"] == "goal"
        path = np.array(body["path"])
        assert np.allclose(path[0], scene.start) and np.linalg.norm(path[-1] - scene.goal) < 0.45
        assert np.allclose(body["smoothed"][0], scene.start) and len(body["smoothed"]) == len(path)
        assert body["steps"] == len(path) - 1
    assert "rlslm (sigma 24)" in capsys.readouterr().out


def test_sigma_outside_the_trained_range_is_refused(tmp_path, capsys):
    assert run_cli(main, ["--sigma", "30", "--out", str(tmp_path / "t.json")]) == 1
    assert "--sigma must lie in [0, 24.0]" in capsys.readouterr().err
    assert not (tmp_path / "t.json").exists()
