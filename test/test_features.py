"""The generalist observations: bounded, invariant to where the scene sits, any person count.

The first (static) layout is still read by the first generalists; the current one adds the
map, walking persons and 41 actions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlslm_ros.core.features import (
    CLEARANCE_SCALE_M,
    PROBE_DISTANCES_M,
    GeneralistObservation,
    StaticGeneralistObservation,
)
from rlslm_ros.core.scenario import Person, Room, Scenario
from rlslm_ros.core.slm import discomfort
from rlslm_ros.core.world import Obstacle

OBS = StaticGeneralistObservation()
ROOM = Room().to_map()
BIG = None  # free space
N = OBS.task.n_headings
K = len(PROBE_DISTANCES_M)


def split(obs):
    progress = obs[:N]
    disc = obs[N:N + N * K].reshape(N, K)
    inside = obs[N + N * K:N + 2 * N * K].reshape(N, K)
    clearance = obs[N + 2 * N * K:N + 2 * N * K + N]
    return progress, disc, inside, clearance, obs[-3:]


def test_layout_and_hand_values():
    agent, goal = np.array([2.0, 2.0]), np.array([2.0 + 4.5, 2.0])  # goal straight along +x
    person = np.array([[3.0, 2.0, math.pi]])  # 1 m ahead, facing the agent
    obs = OBS.build(agent, goal, person, sigma=1.0, world=ROOM)
    progress, disc, inside, clearance, scalars = split(obs)
    assert progress[0] == np.float32(1.0)  # straight at the goal: a full step of progress
    assert progress[N // 2] == np.float32(-1.0)  # straight away
    # Heading 0 probe at 0.45 m: agent faces the person 0.55 m away, face to face.
    expected = discomfort(np.array([2.45, 2.0]), 0.0, person)
    assert disc[0, 0] == np.float32(math.sqrt(expected))
    assert inside[N // 2, 3] == 0.0 and inside[0, 3] == 1.0  # 3.6 m behind is through the wall
    # Clearance: heading 0 walks to 0.55 m short of the person; heading 5 (+y) passes at 1 m.
    assert clearance[0] == np.float32(0.55 / 1.5)
    assert clearance[5] == np.float32(1.0 / 1.5)
    assert clearance[N // 2] == np.float32(1.0 / 1.5)  # walking away: nearest is the start
    assert OBS.safe_mask(obs).all()
    close = OBS.build(agent, goal, np.array([[2.7, 2.0, math.pi]]), sigma=1.0, world=ROOM)
    mask = OBS.safe_mask(close)
    assert not mask[0] and mask[N // 2]  # 0.25 m short of the person is inside the zone
    assert scalars[0] == np.float32(4.5 / math.hypot(15, 15))
    assert scalars[1] == np.float32(math.log(2.0) / math.log(25.0)) and scalars[2] == 0.0  # sigma 1, log1p over 24
    assert OBS.space().contains(obs)


def test_actions_are_relative_to_the_goal_heading():
    agent = np.array([5.0, 5.0])
    for k in range(N):
        yaw = 2 * math.pi * k / N + 0.05
        goal = agent + 6.0 * np.array([math.cos(yaw), math.sin(yaw)])
        assert OBS.absolute_action(0, agent, goal) == k
        assert OBS.absolute_action(3, agent, goal) == (k + 3) % N
        assert OBS.relative_action((k + 3) % N, agent, goal) == 3


@settings(max_examples=60, deadline=None)
@given(
    shift=st.tuples(st.floats(-300, 300), st.floats(-300, 300)),
    turns=st.integers(0, 19),
    n_persons=st.integers(0, 6),
    seed=st.integers(0, 10_000),
)
def test_invariant_to_translating_and_rotating_the_scene(shift, turns, n_persons, seed):
    rng = np.random.default_rng(seed)
    agent = np.array([500.0, 500.0])
    goal = agent + rng.uniform(-8, 8, 2)
    persons = np.c_[agent + rng.uniform(-5, 5, (n_persons, 2)), rng.uniform(-math.pi, math.pi, n_persons)]
    base = OBS.build(agent, goal, persons, 0.7, BIG)
    phi = 2 * math.pi * turns / N  # rotations by lattice steps keep the lattice
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])

    def move(xy):
        return (xy - agent) @ rot.T + agent + np.array(shift)

    moved = np.c_[move(persons[:, :2]), persons[:, 2] + phi] if n_persons else persons
    other = OBS.build(move(agent), move(goal), moved, 0.7, BIG)
    assert np.allclose(base, other, atol=2e-4)


def test_any_person_count_fits_the_space():
    rng = np.random.default_rng(3)
    space = OBS.space()
    for k in (0, 1, 12, 200):
        persons = np.c_[rng.uniform(0, 15, (k, 2)), rng.uniform(-3, 3, k)]
        obs = OBS.build(np.array([7.0, 7.0]), np.array([1.0, 1.0]), persons, 2.5, ROOM)
        assert obs.shape == (OBS.size,) and space.contains(obs) and np.all(np.isfinite(obs))


# --- the current layout: maps, walking persons, 41 actions ---------------------------------------

NEW = GeneralistObservation()


def parts(obs):
    off = NEW._offsets()
    return {k: obs[v] for k, v in off.items()}


def test_current_layout_hand_values_in_free_space():
    agent, goal = np.array([2.0, 2.0]), np.array([6.5, 2.0])
    person = np.array([[3.0, 2.0, math.pi, 0.0, 0.0]])  # 1 m ahead, standing, facing the agent
    obs = NEW.build(agent, goal, person, sigma=1.0)
    p = parts(obs)
    assert obs.shape == (NEW.size,) == (195,) and NEW.n_actions == 41 and NEW.space().contains(obs)
    assert p["progress"][0] == np.float32(1.0) and p["progress"][N // 2] == np.float32(-1.0)
    expected = discomfort(np.array([2.45, 2.0]), 0.0, person[:, :3])
    assert p["discomfort"].reshape(N, K)[0, 0] == np.float32(math.sqrt(expected))
    assert np.all(p["ray"] == 1.0)  # free space: nothing in the way
    # heading 0: full step to 0.55 m short; half step to 0.775 m; the stay: 1 m
    assert p["full_clearance"][0] == np.float32(0.55 / CLEARANCE_SCALE_M)
    assert p["half_clearance"][0] == np.float32((1.0 - 0.225) / CLEARANCE_SCALE_M)
    assert p["stay_clearance"][0] == np.float32(1.0 / CLEARANCE_SCALE_M)
    # scalars: D / 20 m, sigma, residual 0, goal-vs-descent 0
    assert p["scalars"][0] == np.float32(4.5 / 20.0) and p["scalars"][2] == 0.0 and p["scalars"][3] == 0.0
    # the one person listed: 1 m ahead in the reference frame, standing
    np.testing.assert_allclose(p["persons"][:5], [1.0 / 6.0, 0.0, 0.0, 0.0, 1.0], atol=1e-7)
    assert not np.any(p["persons"][5:])
    # moves: full, half, stay
    assert NEW.motion(0, agent, goal) == (0.45, 0)
    assert NEW.motion(N + 5, agent, goal) == (0.225, 5)
    assert NEW.motion(2 * N, agent, goal) == (0.0, None)
    assert NEW.action_of(0.225, 5, agent, goal) == N + 5 and NEW.action_of(0.0, None, agent, goal) == 2 * N


def test_walking_persons_are_predicted_to_each_probe_and_each_move():
    agent, goal = np.array([0.0, 0.0]), np.array([8.0, 0.0])
    # a person 3.6 m ahead and 1.8 m to the left, walking toward the line at 0.5 m/s (-y)
    walker = np.array([[3.6, 1.8, -math.pi / 2, 0.0, -0.5]])
    obs = NEW.build(agent, goal, walker, sigma=1.0, step_time_s=0.45)
    disc = parts(obs)["discomfort"].reshape(N, K)
    # probe k at r_k is reached after r_k / (1 m/s): the person is then at (3.6, 1.8 - 0.5 r_k)
    for k, r in enumerate(PROBE_DISTANCES_M):
        at = np.array([[3.6, 1.8 - 0.5 * r, -math.pi / 2]])
        assert disc[0, k] == np.float32(math.sqrt(min(float(discomfort(np.array([r, 0.0]), 0.0, at)), 4.0)))
    # the listed velocity, in the reference frame (heading 0 = +x): (0, -0.5) / 2 m/s
    np.testing.assert_allclose(parts(obs)["persons"][2:4], [0.0, -0.25], atol=1e-7)
    # a person 1 m to the left of the first half step, walking at 1 m/s toward the line (-y)
    near = np.array([[0.5, 1.0, -math.pi / 2, 0.0, -1.0]])
    p = parts(NEW.build(agent, goal, near, sigma=1.0, step_time_s=0.45))
    # the stay: it walks to (0.5, 0.55) during the step
    assert p["stay_clearance"][0] * CLEARANCE_SCALE_M == pytest.approx(math.hypot(0.5, 0.55), rel=1e-6)
    # a full step east: robot x = t, person y = 1 - t (t in s, 0.45 s): closest at the end, (0.05, 0.55)
    assert p["full_clearance"][0] * CLEARANCE_SCALE_M == pytest.approx(math.hypot(0.05, 0.55), rel=1e-6)


def test_the_map_scan_and_the_geodesic_progress():
    wall = Obstacle("wall", points=((5.0, 0.0), (5.0, 12.0)), thickness_m=0.2)
    scene = Scenario("w", (3.0, 3.0), (8.0, 3.0), room=Room(), obstacles=(wall,)).validate()
    geo = scene.geodesic()
    obs = NEW.build(np.array(scene.start), np.array(scene.goal), np.zeros((0, 5)), 1.0, scene.static_map, geo)
    p = parts(obs)
    g, _, offset = NEW.reference(np.array(scene.start), np.array(scene.goal), geo)
    # the descent points at the wall's end, clear of it by the robot's radius, (5, 12.4): 78 degrees
    # (lattice heading 4); the goal is due east
    descent = math.atan2(12.4 - 3.0, 5.0 - 3.0)
    assert g == 4 and offset == pytest.approx(-descent, abs=0.1)
    east = (0 - g) % N
    # east, the wall face at x = 4.9: the disc stops at 4.6, 1.6 m on
    assert p["ray"][east] * NEW.ray_max_m == pytest.approx(1.6, abs=0.026)
    assert p["progress"][0] > 0.9  # along the descent: almost a full step of geodesic progress
    assert p["progress"][east] < 0.3  # east, into the wall's side: the geodesic distance barely falls
    assert NEW.map_free(obs)[east] and NEW.map_free(obs)[-1]


def test_current_layout_is_invariant_to_translating_and_rotating_a_mapped_scene():
    wall = Obstacle("rectangle", center=(7.0, 8.0), size=(2.0, 0.6), yaw_rad=0.3)
    scene = Scenario("m", (2.0, 3.0), (12.0, 12.0), (Person(5.0, 5.5, 1.0, 0.3, -0.2),), room=Room(),
                     obstacles=(wall,)).validate()
    for dx, dy, turns in ((-1000.0, 250.0, 0), (3.0, -4.0, 1), (0.0, 0.0, 2), (17.0, 5.0, 3)):
        moved = scene.transformed(dx, dy, turns)
        views = []
        for sc in (scene, moved):
            state = np.array([[p.x, p.y, p.yaw, p.vx, p.vy] for p in sc.persons])
            views.append(NEW.build(np.array(sc.start), np.array(sc.goal), state, 1.0, sc.static_map, sc.geodesic()))
        np.testing.assert_allclose(views[0], views[1], atol=2e-3)


def test_current_layout_fits_the_space_for_any_crowd():
    rng = np.random.default_rng(5)
    space = NEW.space()
    for k in (0, 1, 6, 13, 300):
        persons = np.c_[rng.uniform(0, 15, (k, 2)), rng.uniform(-3, 3, k), rng.uniform(-3, 3, (k, 2))]
        obs = NEW.build(np.array([7.0, 7.0]), np.array([1.0, 1.0]), persons, 24.0, ROOM)
        assert space.contains(obs) and np.all(np.isfinite(obs))


def test_walker_slack_hand_values():
    # one person 2 m ahead on the goal line, walking at the robot at 1 m/s; need 0.65 + 0.15 * 1 = 0.8 m
    agent, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    walker = np.array([[2.0, 0.0, math.pi, -1.0, 0.0]])
    obs = NEW.build(agent, goal, walker, sigma=1.0, step_time_s=0.45)
    first, ahead = NEW.walker_slack_m(obs, 0.65, margin_s=0.15, hold_steps=3, hold_margin_s=0.2)
    stay, toward = 2 * N, 0
    # the stay: the person closes to 1.55 m; then the best way on is backing off at its speed (the
    # gap stays 1.55 m), which the held move must keep 0.8 + 0.2 = 1.0 m: slack 0.55
    assert first[stay] == pytest.approx(1.55 - 0.8, abs=1e-5)
    assert ahead[stay] == pytest.approx(1.55 - 1.0, abs=1e-5)
    # a full step toward: both close 0.45 m, 1.1 m left; backing off then holds it: 1.1 - 1.0
    assert first[toward] == pytest.approx(1.1 - 0.8, abs=1e-5)
    assert ahead[toward] == pytest.approx(1.1 - 1.0, abs=1e-5)
    # without margins the first slack is the clearance the observation holds (capped), less the distance
    plain, _ = NEW.walker_slack_m(obs, 0.65)
    np.testing.assert_allclose(np.minimum(plain, CLEARANCE_SCALE_M - 0.65), NEW.clearances_m(obs) - 0.65, atol=1e-5)
    # the one-step lookahead agrees with recoverable_mask
    _, once = NEW.walker_slack_m(obs, 0.65, hold_steps=1)
    np.testing.assert_array_equal(once >= 0, NEW.recoverable_mask(obs, 0.65))
    with pytest.raises(ValueError, match="hold_steps"):
        NEW.walker_slack_m(obs, 0.65, hold_steps=0)
