"""The oracle among walking persons, as a teacher and a reference: the environment's forecast of
its crowd, forks, the space-time plan replayed as the episode, and replanning where the crowd
reacts to the robot."""

import dataclasses

import numpy as np
import pytest

from rlslm_ros.core.crowdnav import crowdnav_circle
from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.episode import run_episode
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.scenario import Person, Scenario
from rlslm_ros.planning.follower import OraclePolicy
from rlslm_ros.planning.oracle import plan_oracle


def crossing() -> Scenario:
    # One person walking across the robot's line at 1 m/s, timed to meet it in the middle.
    return Scenario("cross", (0.0, 0.0), (8.0, 0.0), (Person(4.0, -4.0, np.pi / 2, 0.0, 1.0, (4.0, 6.0)),),
                    crowd=CrowdParams(model="orca", symmetry_noise=0.0))


def test_the_forecast_is_how_the_environment_moves_the_crowd():
    env = SocialNavEnv(crossing(), obs_mode="generalist")
    env.reset(seed=3)
    forecast = env.persons_forecast(6)
    seen = [env.persons_state[:, :3].copy()]
    for _ in range(6):
        env.step(env.action_of_heading(None, 0.0))  # stay: an invisible robot changes nothing
        seen.append(env.persons_state[:, :3].copy())
    np.testing.assert_allclose(forecast, np.stack(seen), atol=1e-12)
    assert forecast.shape == (7, 1, 3) and forecast[-1, 0, 1] > forecast[0, 0, 1] + 2.0  # it walked on


def test_a_fork_continues_exactly_as_the_original():
    env = SocialNavEnv(crowdnav_circle(1, seed=1)[0], obs_mode="generalist")
    env.reset(seed=0)
    for a in (0, 0, 40):
        env.step(a)
    fork = env.fork()
    for a in (3, 20, 0, 40):
        a_obs, a_rew, *_ = env.step(a)
        b_obs, b_rew, *_ = fork.step(a)
        np.testing.assert_array_equal(a_obs, b_obs)
        assert a_rew == b_rew
    assert len(fork.path) == len(env.path) and fork.path is not env.path


def test_the_oracle_episode_is_its_space_time_plan():
    scene = crossing()
    env = SocialNavEnv(scene, obs_mode="generalist", sigma=1.0)
    teacher = OraclePolicy()
    episode = run_episode(env, teacher, seed=0)
    assert episode.reason == "goal" and teacher.replans == 0
    np.testing.assert_allclose(episode.path, teacher.plan.path, atol=1e-12)
    assert episode.total_reward == pytest.approx(teacher.plan.return_, abs=1e-9)
    # ... and it never touches the walking person, which the same plan against the person
    # standing where it started would (the person walks into that path)
    gaps = np.linalg.norm(episode.persons_path[:, 0, :2] - episode.path, axis=1)
    assert gaps.min() >= env.task.collision_distance_m
    static = plan_oracle(scene, sigma=1.0, actions="generalist", task=env.task)
    replay = SocialNavEnv(scene, obs_mode="generalist", sigma=1.0)
    replay.reset(seed=0)
    reasons = []
    for length, k in zip(static.lengths, static.actions, strict=True):
        *_, info = replay.step(replay.action_of_heading(None if k < 0 else int(k), float(length)))
        reasons.append(info["reason"])
        if info["reason"]:
            break
    assert "collision_person" in reasons


def test_the_oracle_replans_where_the_crowd_sees_the_robot():
    scene = dataclasses.replace(crossing(), crowd=CrowdParams(model="orca", robot_visible=True, symmetry_noise=0.0))
    env = SocialNavEnv(scene, obs_mode="generalist", sigma=1.0)
    teacher = OraclePolicy()
    episode = run_episode(env, teacher, seed=0)
    assert episode.reason == "goal"
    assert teacher.replans >= 1  # the person gave way, off the forecast


def test_a_crowded_search_falls_back_to_a_weighted_one():
    scene = crowdnav_circle(1, seed=1, humans=10)[0]
    env = SocialNavEnv(scene, obs_mode="generalist", sigma=12.0)
    teacher = OraclePolicy(max_expansions=5000, fallback_weight=5.0)
    episode = run_episode(env, teacher, seed=0)
    assert teacher.fallbacks >= 1 and episode.reason == "goal"
    strict = OraclePolicy(max_expansions=5000)
    with pytest.raises(RuntimeError, match="gave up after 5000 expansions"):
        run_episode(SocialNavEnv(scene, obs_mode="generalist", sigma=12.0), strict, seed=0)
    # the weighted search has a cap of its own
    capped = OraclePolicy(max_expansions=5000, fallback_weight=5.0, fallback_max_expansions=10)
    with pytest.raises(RuntimeError, match="gave up after 10 expansions"):
        run_episode(SocialNavEnv(scene, obs_mode="generalist", sigma=12.0), capped, seed=0)
