"""The generalist: a tiny end-to-end training run through the CLI, and model-file errors."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rlslm_ros.cli.train import main as train_main
from rlslm_ros.core.features import GeneralistObservation
from rlslm_ros.core.generalist import GeneralistPolicy, StandingShield
from rlslm_ros.core.model_files import GENERALIST_FORMAT, ModelFileError
from rlslm_ros.core.policy import StepPolicy
from rlslm_ros.core.random_scenes import random_scene
from rlslm_ros.core.scenario import Room
from rlslm_ros.planning.scoring import run_policy
from rlslm_ros.training.generalist import GeneralistConfig

TINY = [
    "--set", "demo_scenes=12", "--set", "dagger_rounds=1", "--set", "dagger_episodes=4", "--set", "bc_epochs=2",
    "--set", "dagger_epochs=1", "--set", "refit_epochs=1", "--set", "eval_scenes=3", "--set", "eval_sigmas=[1.0]",
    "--set", "eval_every=100",
    "--set", "workers=1", "--set", "n_envs=2", "--steps", "200", "--no-progress",
    "--set", "dagger_phases=[{name: hrsc, rounds: 1, dagger_episodes: 2, kind_weights: [0, 0, 0, 0, 0, 1], "
             "moving_share: 0.0, crossing_share: 0.0}]",
]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "run"
    assert train_main(["--generalist", "--seed", "3", "--out", str(out), *TINY]) == 0
    return out


def test_tiny_generalist_run_writes_its_folder(tiny_run):
    for name in ("model.zip", "model.json", "config.json", "evaluations.csv", "training.csv", "learning_curve.png"):
        assert (tiny_run / name).is_file(), name
    assert any((tiny_run / "tb").rglob("events.out.tfevents.*"))
    manifest = json.loads((tiny_run / "model.json").read_text())
    assert manifest["format"] == GENERALIST_FORMAT and manifest["seed"] == 3
    assert manifest["command"].startswith("rlslm-train --generalist --seed 3")
    assert manifest["obs_size"] == GeneralistObservation().size
    assert manifest["best_checkpoint"]["stage"] in {"warm_start", "a2c", "a2c_final"}
    stages = [line.split(",")[0] for line in (tiny_run / "training.csv").read_text().splitlines()[1:]]
    # the first rounds on the whole mix, then the phase's, then the refit from the initial weights
    assert stages == ["bc", "dagger1", "hrsc1", "refit"]
    assert manifest["dagger_episodes"] == 4 + 2


def test_loaded_model_drives_the_env_and_the_step_interface(tiny_run):
    policy = GeneralistPolicy.load(tiny_run / "model.zip")
    scene = random_scene(11)
    path, reason = run_policy(policy, scene, sigma=1.0)
    assert reason in {"goal", "collision_map", "collision_person", "step_limit"}
    assert np.allclose(path[0], scene.start)
    yaw = StepPolicy(policy).next_yaw(np.array(scene.start), 0.0, np.array(scene.goal), scene.persons_array(), 1.0)
    k = yaw / (2 * np.pi / 20)
    assert abs(k - round(k)) < 1e-9 and -np.pi <= yaw <= np.pi


def test_shield_never_steps_into_the_intimate_zone(tiny_run):
    policy = GeneralistPolicy.load(tiny_run / "model.zip")
    obs_builder = GeneralistObservation()
    rng = np.random.default_rng(0)
    for _ in range(50):
        agent = rng.uniform(3, 12, 2)
        persons = np.c_[agent + rng.uniform(-1, 1, (3, 2)), rng.uniform(-3, 3, 3)]
        persons = persons[np.linalg.norm(persons[:, :2] - agent, axis=1) > 0.5]
        goal = rng.uniform(0.5, 14.5, 2)
        obs = obs_builder.build(agent, goal, persons, 1.0, Room().to_map())
        action = int(policy.act(obs))
        if obs_builder.safe_mask(obs).any():
            # among standing persons the actor's own choice may squeeze down to 0.605 m (the discs touch at 0.6 m)
            assert obs_builder.map_free(obs)[action]
            assert obs_builder.clearances_m(obs)[action] >= StandingShield().squeeze_m


def test_bad_model_files_give_one_line_errors(tmp_path, tiny_run):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        GeneralistPolicy.load(tmp_path / "missing.zip")
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes((tiny_run / "model.zip").read_bytes()[:2000])
    with pytest.raises(ModelFileError, match="truncated.zip.*not a zip archive"):
        GeneralistPolicy.load(truncated)
    foreign = tmp_path / "foreign.zip"
    with zipfile.ZipFile(foreign, "w") as archive:
        archive.writestr("hello.txt", "not a model")
    with pytest.raises(ModelFileError, match="foreign.zip.*not a Stable-Baselines3 model"):
        GeneralistPolicy.load(foreign)
    for err in (ModelFileError,):
        try:
            GeneralistPolicy.load(foreign)
        except err as exc:
            assert "\n" not in str(exc)


def test_paper_mode_model_is_refused(tmp_path):
    from stable_baselines3 import A2C

    from rlslm_ros.core.env import SocialNavEnv

    model = A2C("MlpPolicy", SocialNavEnv(random_scene(5)), device="cpu")
    with pytest.raises(ModelFileError, match="expects observations of shape"):
        GeneralistPolicy(model, source="paper.zip")


def test_config_overrides_are_type_checked():
    cfg = GeneralistConfig().with_overrides({"demo_scenes": 10, "sigma_range": [0, 1], "gamma": 0.9})
    assert cfg.demo_scenes == 10 and cfg.sigma_range == (0.0, 1.0) and cfg.gamma == 0.9
    with pytest.raises(ValueError, match="unknown generalist setting"):
        GeneralistConfig().with_overrides({"speed": 1})
    with pytest.raises(ValueError, match="expects an integer"):
        GeneralistConfig().with_overrides({"demo_scenes": 1.5})
    with pytest.raises(ValueError, match="list of numbers"):
        GeneralistConfig().with_overrides({"eval_sigmas": "x"})


def test_dagger_phases_come_from_yaml_and_are_checked():
    cfg = GeneralistConfig().with_overrides({"dagger_phases": [
        {"name": "free", "rounds": 2, "kind_weights": [0, 0, 0, 0, 0, 1], "crossing_share": 0.0}]})
    (phase,) = cfg.dagger_phases
    assert phase.rounds == 2 and phase.kind_weights == (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    phase_mix = cfg.for_phase(phase).scene_mix()
    assert phase_mix.crossing_share == 0.0 and phase_mix.building.kind_weights[:5] == (0.0,) * 5
    assert phase_mix.moving_share == cfg.scene_mix().moving_share  # a setting it leaves keeps the run's
    # the manifest's config reads back as the same settings
    assert GeneralistConfig().with_overrides(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown keys \\['speed'\\]"):
        GeneralistConfig().with_overrides({"dagger_phases": [{"name": "x", "rounds": 1, "speed": 2}]})
    with pytest.raises(ValueError, match="needs 6 weights"):
        GeneralistConfig().with_overrides({"dagger_phases": [{"name": "x", "rounds": 1, "kind_weights": [1, 2]}]})
    with pytest.raises(ValueError, match="rounds must be an integer"):
        GeneralistConfig().with_overrides({"dagger_phases": [{"name": "x", "rounds": -1}]})
    with pytest.raises(ValueError, match="a name and rounds"):
        GeneralistConfig().with_overrides({"dagger_phases": [{"rounds": 1}]})


def test_an_ablation_generalist_trains_and_probes_its_own_field(tmp_path):
    from rlslm_ros.core.params import SLMParams

    out = tmp_path / "wo_hrsc"
    assert train_main(["--generalist", "--seed", "4", "--variant", "wo_hrsc", "--out", str(out), *TINY]) == 0
    manifest = json.loads((out / "model.json").read_text())
    assert manifest["slm_variant"] == "wo_hrsc" and manifest["config"]["slm_variant"] == "wo_hrsc"
    policy = GeneralistPolicy.load(out / "model.zip")
    assert policy.observation.params == SLMParams.variant("wo_hrsc") != SLMParams()
    # A person facing away from the agent: without HRSC the rear is as uncomfortable as the front
    # at the same distance, so the probes of the two fields must differ.
    full_obs = GeneralistObservation().build(np.array([5.0, 5.0]), np.array([10.0, 5.0]),
                                             np.array([[6.5, 5.0, 0.0]]), 1.0, Room().to_map())
    ablated_obs = policy.observation.build(np.array([5.0, 5.0]), np.array([10.0, 5.0]),
                                           np.array([[6.5, 5.0, 0.0]]), 1.0, Room().to_map())
    assert not np.allclose(full_obs, ablated_obs)
    # The bundled model is the full SLM's; an ablation is never installed over it.
    with pytest.raises(ValueError, match="--install"):
        train_main(["--generalist", "--variant", "wo_cac", "--out", str(tmp_path / "x"), "--install", *TINY])
    with pytest.raises(ValueError, match="unknown SLM"):
        GeneralistConfig(slm_variant="wo_everything")


def test_a_manifest_with_an_unknown_variant_is_refused(tmp_path, tiny_run):
    bad = tmp_path / "bad.zip"
    bad.write_bytes((tiny_run / "model.zip").read_bytes())
    manifest = json.loads((tiny_run / "model.json").read_text())
    manifest["slm_variant"] = "wo_everything"
    bad.with_suffix(".json").write_text(json.dumps(manifest))
    with pytest.raises(ModelFileError, match="bad.zip.*SLM variant 'wo_everything'.*unknown SLM"):
        GeneralistPolicy.load(bad)


@pytest.mark.slow
def test_the_oracle_stages_run_on_a_local_ray_cluster(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    assert train_main(["--generalist", "--seed", "5", "--out", str(out), "--ray-address", "local", *TINY]) == 0
    manifest = json.loads((out / "model.json").read_text())
    assert manifest["oracle_backend"] == "ray local" and manifest["pairs"] > 0
    assert isinstance(GeneralistPolicy.load(out / "model.zip"), GeneralistPolicy)


def test_ray_address_needs_the_generalist():
    with pytest.raises(ValueError, match="needs --generalist"):
        train_main(["--ray-address", "local", "--out", "x"])


def test_a_stopped_run_resumes_from_its_pairs(tmp_path, tiny_run):
    # A run stopped during DAgger has pairs.npz but no model.zip yet: it resumes from the pairs.
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    (stopped / "pairs.npz").write_bytes((tiny_run / "pairs.npz").read_bytes())
    with np.load(stopped / "pairs.npz") as data:
        n_pairs = len(data["ys"])
    settings = tmp_path / "resume.yaml"
    settings.write_text(f"resume_from: {stopped}\ndemo_scenes: 1\n")
    out = tmp_path / "resumed"
    assert train_main(["--generalist", "--seed", "3", "--config", str(settings), "--out", str(out), *TINY]) == 0
    manifest = json.loads((out / "model.json").read_text())
    assert manifest["config"]["resume_from"] == str(stopped)
    assert manifest["pairs"] > n_pairs  # the resumed DAgger round added its own
    # a finished run resumes from its checkpoint too
    settings.write_text(f"resume_from: {out}\n")
    assert train_main(["--generalist", "--config", str(settings), "--out", str(tmp_path / "again"), *TINY]) == 0


def test_resume_and_config_errors_are_one_line(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    settings = tmp_path / "s.yaml"
    settings.write_text(f"resume_from: {empty}\n")
    with pytest.raises(ValueError, match="needs pairs.npz"):
        train_main(["--generalist", "--config", str(settings), "--out", str(tmp_path / "o"), *TINY])
    settings.write_text("- just\n- a list\n")
    with pytest.raises(ValueError, match="expected a mapping"):
        train_main(["--generalist", "--config", str(settings), "--out", str(tmp_path / "o"), *TINY])
    with pytest.raises(ValueError, match="no_such_file"):
        train_main(["--generalist", "--config", str(tmp_path / "no_such_file.yaml"), "--out", str(tmp_path / "o"),
                    *TINY])
