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
from rlslm_ros.core.generalist import GeneralistPolicy, StandingDetour, StandingShield, WalkerShield
from rlslm_ros.core.scenario import Person, Scenario
from rlslm_ros.core.world import GeodesicField, Obstacle, StaticMap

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


# ------------------------------------------------------------------------------ the detour
_ROW = tuple(Person(3.0, float(y), math.pi) for y in np.arange(-2.7, 2.71, 0.9))  # 0.9 m apart: no way through


def test_the_detour_field_goes_around_a_row_of_standing_persons():
    xy = np.array([[p.x, p.y] for p in _ROW])
    field = StandingDetour().field(None, np.zeros(2), np.array([6.0, 0.0]), xy, 0.3)
    # the robot's centre keeps 0.8 m from each person: the shortest way is tangent to the 0.8 m
    # circle round an end person (3, 2.7), over its arc, and tangent down to the goal
    r, d1 = 0.8, math.hypot(3.0, 2.7)
    arc = 2 * math.pi - 2 * math.atan2(3.0, 2.7) - 2 * math.acos(r / d1)
    shortest = 2 * math.sqrt(d1**2 - r**2) + r * arc
    assert shortest == pytest.approx(9.40, abs=0.01)
    # D = the march less its 0.15 m slack; the discs drawn on 10 cm cells are a little larger, so
    # the march is a little longer (within 4%), never shorter
    d = float(field.distance_m(np.zeros(2)))
    assert shortest - 0.15 - 0.02 <= d <= 1.04 * shortest
    # off the axis of symmetry, toward the nearer end of the row (tangent to its circle at about
    # 0.93 rad from +x from the axis), not into the row
    assert field.descent_direction(np.array([0.0, 0.5]))[1] > 0.6
    # a goal ringed by persons 0.9 m apart has no way in
    ring = np.array([[6.0 + 1.2 * math.cos(a), 1.2 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 9)[:-1]])
    assert StandingDetour().field(None, np.zeros(2), np.array([6.0, 0.0]), ring, 0.3) is None
    # a robot already 0.62 m from a person is left outside that person's disc
    near = StandingDetour().field(None, np.zeros(2), np.array([6.0, 0.0]), np.array([[0.0, 0.62]]), 0.3)
    assert near is not None and math.isfinite(float(near.distance_m(np.zeros(2))))


def test_the_detour_field_keeps_the_map():
    # a room 8 m x 4 m with a wall across x = 4 open at y > 3: a person in the opening closes it
    world = StaticMap.from_obstacles([Obstacle("rectangle", center=(4.0, 1.5), size=(0.2, 3.0))],
                                     base=StaticMap.room(8.0, 4.0))
    goal, robot = np.array([6.0, 1.0]), np.array([2.0, 1.0])
    assert StandingDetour().field(world, robot, goal, np.array([[4.0, 3.5]]), 0.3) is None
    # a person out of the way: the way through the opening, as on the map alone
    around = float(StandingDetour().field(world, robot, goal, np.array([[1.0, 3.5]]), 0.3).distance_m(robot))
    assert around == pytest.approx(float(GeodesicField(world, goal, 0.3).distance_m(robot)), abs=0.05)
    assert around > 4.0 + 1.0


def test_a_robot_held_back_by_standing_persons_takes_the_detour():
    # an actor that always heads for the goal, behind a row of persons it may not pass between:
    # without the detour it searches in front of the row; with it, it walks round the row's end
    env = SocialNavEnv(Scenario("row", (0.0, 0.0), (6.0, 0.0), _ROW), sigma=1.0, obs_mode="generalist")
    policy = _policy(walkers=WalkerShield())
    assert policy.detour == StandingDetour()
    episode = run_episode(env, policy, max_steps=100)
    assert episode.reason == "goal" and episode.steps <= 45, episode.steps
    persons = np.array([[p.x, p.y] for p in _ROW])
    assert np.linalg.norm(episode.path[:, None, :] - persons[None], axis=-1).min() >= 0.605 - 1e-9
    # without the detour, where the shield leaves only moves the actor rates alike, the comfort
    # cost-to-go takes the way round too; without either the robot searches in front of the row
    policy.detour = None
    assert run_episode(env, policy, max_steps=100).reason == "goal"
    policy.choice = None
    assert run_episode(env, policy, max_steps=100).reason != "goal"


def test_the_detour_leaves_a_robot_that_keeps_getting_closer_alone():
    # paths that reach a new lowest distance to the goal at least every few steps never change
    env = SocialNavEnv(Scenario("pass", (0.0, 0.0), (8.0, 0.0), (Person(4.0, 0.9, -math.pi / 2),)), sigma=1.0,
                       obs_mode="generalist")
    with_detour = run_episode(env, _policy(walkers=WalkerShield()), max_steps=60)
    plain = _policy(walkers=WalkerShield())
    plain.detour = None
    assert with_detour.reason == "goal"
    np.testing.assert_array_equal(with_detour.path, run_episode(env, plain, max_steps=60).path)


@pytest.mark.parametrize("field,value", [("patience_steps", 0), ("patience_steps", 2.5), ("clearance_m", 0.0),
                                         ("resolution_m", -0.1), ("margin_m", math.nan), ("rebuild_m", 0.0)])
def test_standing_detour_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=f"StandingDetour.{field}"):
        StandingDetour(**{field: value})


def test_an_observation_with_another_distance_field():
    scene = Scenario("obs", (0.0, 0.0), (6.0, 0.0), _ROW)
    env = SocialNavEnv(scene, sigma=1.0, obs_mode="generalist")
    obs, _ = env.reset()
    np.testing.assert_array_equal(env.observe(), obs)
    np.testing.assert_array_equal(env.observe(env.geodesic), obs)
    field = StandingDetour().field(None, env.agent_xy, env.goal_xy, np.array([[p.x, p.y] for p in _ROW]), 0.3)
    around = env.observe(field)
    assert not np.array_equal(around, obs)
    # relative action 0 follows the field's descent there, the episode's own along the goal line
    _, k = env.motion_of_action(0, geodesic=field)
    assert k != env.motion_of_action(0)[1] == 0
    length, k_half = env.motion_of_action(OBS.task.n_headings, geodesic=field)  # a half step
    assert length == pytest.approx(0.5 * OBS.task.step_length_m) and k_half == k
    assert env.action_of_heading(k, length) == OBS.task.n_headings + (k % OBS.task.n_headings)
    with pytest.raises(ValueError, match="no distance field"):
        SocialNavEnv(scene, sigma=1.0, obs_mode="paper").observe(field)
