"""The generalist's shield: what it lets the actor do among standing and walking persons."""

import math

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.episode import run_episode
from rlslm_ros.core.features import GeneralistObservation
from rlslm_ros.core.generalist import GeneralistPolicy, StandingShield, WalkerShield
from rlslm_ros.core.scenario import Person, Scenario

OBS = GeneralistObservation()
TOWARD = 0  # the full step along the reference heading (toward the goal in free space)


class _Model:
    """Stands in for an SB3 model with the generalist's spaces."""

    observation_space = gymnasium.spaces.Box(-10, 10, (OBS.size,), np.float32)
    action_space = gymnasium.spaces.Discrete(OBS.n_actions)


class _Fixed(GeneralistPolicy):
    """An actor that puts half its weight on ``favourite`` and spreads the rest evenly."""

    favourite = TOWARD

    def action_probs(self, obs):
        p = np.full(np.shape(obs)[:-1] + (OBS.n_actions,), 0.5 / (OBS.n_actions - 1))
        p[..., self.favourite] = 0.5
        return p


STANDING = StandingShield()


def _policy(walkers, favourite: int = TOWARD, standing: StandingShield | None = STANDING) -> GeneralistPolicy:
    policy = _Fixed(_Model(), OBS, walkers=walkers, standing=standing)
    policy.favourite = favourite
    return policy


def _head_on(distance_m: float) -> np.ndarray:
    """A person ``distance_m`` ahead on the goal line, walking at the robot at 1 m/s."""
    return OBS.build(np.zeros(2), np.array([10.0, 0.0]), np.array([[distance_m, 0.0, math.pi, -1.0, 0.0]]),
                     sigma=1.0, step_time_s=0.45)


def test_a_walker_coming_head_on_is_given_room_the_one_step_shield_does_not_ask():
    obs = _head_on(1.75)
    # the step toward ends 0.85 m from the walker, and backing off then keeps that: the one-step
    # shield allows it; held for 3 steps, backing off must keep 0.65 + 0.35 = 1.0 m, and it does not
    assert OBS.safe_mask(obs)[TOWARD] and OBS.recoverable_mask(obs)[TOWARD]
    assert int(_policy(walkers=None).act(obs)) == TOWARD
    chosen = int(_policy(walkers=WalkerShield()).act(obs))
    assert chosen != TOWARD
    w = WalkerShield()
    first, ahead = OBS.walker_slack_m(obs, 0.65, w.margin_s, w.hold_steps, w.hold_margin_s)
    assert first[chosen] >= 0 and ahead[chosen] >= 0


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 6))
def test_among_standing_persons_the_walker_lookahead_changes_nothing(seed, n_persons):
    rng = np.random.default_rng(seed)
    agent, goal = rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
    persons = np.c_[agent + rng.uniform(-2, 2, (n_persons, 2)), rng.uniform(-math.pi, math.pi, n_persons)]
    obs = OBS.build(agent, goal, persons, sigma=1.0)
    for favourite in (TOWARD, int(rng.integers(OBS.n_actions))):
        plain = _policy(walkers=None, favourite=favourite).act(obs)
        assert _policy(walkers=WalkerShield(), favourite=favourite).act(obs) == plain


def test_a_batch_is_shielded_row_by_row():
    standing = OBS.build(np.zeros(2), np.array([10.0, 0.0]), np.array([[1.0, 0.3, math.pi]]), sigma=1.0)
    batch = np.stack([_head_on(1.75), standing, _head_on(3.0)])
    policy = _policy(walkers=WalkerShield())
    np.testing.assert_array_equal(policy.act(batch), [int(policy.act(row)) for row in batch])


@pytest.mark.parametrize("field, value", [("margin_s", -0.1), ("hold_margin_s", float("nan")), ("hold_steps", 0),
                                          ("hold_steps", 1.5)])
def test_walker_shield_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=f"WalkerShield.{field}"):
        WalkerShield(**{field: value})


@pytest.mark.parametrize("field, value", [("squeeze_m", -0.1), ("revisit_m", float("inf")), ("memory_steps", 0)])
def test_standing_shield_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=f"StandingShield.{field}"):
        StandingShield(**{field: value})


def test_among_standing_persons_the_actors_choice_may_squeeze_past_but_not_among_walkers():
    # a person 0.75 m ahead and 0.62 m aside: the step toward passes 0.62 m from them
    for velocity, allowed in (((0.0, 0.0), True), ((0.0, -0.5), False)):
        persons = np.array([[0.45, 0.62, -math.pi / 2, *velocity]])
        obs = OBS.build(np.zeros(2), np.array([10.0, 0.0]), persons, sigma=1.0)
        if allowed:
            assert 0.605 <= OBS.clearances_m(obs)[TOWARD] < 0.65
        assert (int(_policy(walkers=WalkerShield()).act(obs)) == TOWARD) is allowed
        assert int(_policy(walkers=WalkerShield(), standing=None).act(obs)) != TOWARD


def test_among_standing_persons_the_robot_neither_waits_nor_goes_back():
    # an actor that always wants to wait, next to a standing person: staying would repeat forever
    scene = Scenario("wait", (0.0, 0.0), (8.0, 0.0), (Person(2.0, 1.5, -math.pi / 2),))
    stay = OBS.stay_action
    env = SocialNavEnv(scene, sigma=1.0, obs_mode="generalist")
    episode = run_episode(env, _policy(walkers=WalkerShield(), favourite=stay), max_steps=30)
    places = np.round(episode.path, 6)
    assert len(np.unique(places, axis=0)) == len(places)  # every step goes somewhere new
    stuck = run_episode(env, _policy(walkers=WalkerShield(), favourite=stay, standing=None), max_steps=30)
    assert np.allclose(stuck.path, scene.start) and len(stuck.path) == 31
