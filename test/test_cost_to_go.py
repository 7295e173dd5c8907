"""The comfort cost-to-go and the move the generalist takes from it among standing persons."""

import math

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlslm_ros.core.cost_to_go import ComfortChoice, ComfortCostToGo
from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.episode import run_episode
from rlslm_ros.core.features import GeneralistObservation
from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.policy import StepPolicy
from rlslm_ros.core.scenario import Person, Scenario
from rlslm_ros.core.world import GeodesicField, Obstacle, StaticMap

TASK = TaskParams()
OBS = GeneralistObservation()
ALPHA_PER_M = TASK.alpha / TASK.step_length_m


def test_without_persons_it_is_alpha_per_step_length_of_the_straight_line():
    goal = np.array([3.0, -2.0])
    togo = ComfortCostToGo(None, (0.0, 0.0), goal, np.zeros((0, 3)), sigma=2.0)
    points = np.array([[0.0, 0.0], [-1.5, 3.0], [5.0, 1.0], [3.0, -2.05]])
    expected = ALPHA_PER_M * np.linalg.norm(points - goal, axis=1)
    # first-order fast marching on 0.1 m cells: within 2.5% plus a cell
    np.testing.assert_allclose(togo.cost(points), expected, rtol=0.025, atol=ALPHA_PER_M * 0.1)
    assert not np.isfinite(togo.cost(np.array([50.0, 0.0])))  # off its grid
    assert not togo.covers(np.array([50.0, 0.0])) and togo.covers(np.array([0.0, 0.0]))


def test_around_a_wall_it_is_the_geodesic_distance():
    room = StaticMap.from_obstacles([Obstacle("wall", points=[(4.0, 0.5), (4.0, 6.0)], thickness_m=0.2)],
                                    base=StaticMap.room(8.0, 8.0, 0.05))
    start, goal = np.array([2.0, 3.0]), np.array([6.0, 3.0])
    togo = ComfortCostToGo(room, start, goal, np.zeros((0, 3)), sigma=1.0)
    geodesic = GeodesicField(room, goal, TASK.robot_radius_m).distance_m(start)
    assert geodesic > 1.4 * np.linalg.norm(goal - start)  # round the wall's end
    assert togo.cost(start) == pytest.approx(ALPHA_PER_M * geodesic, rel=0.03)
    assert not np.isfinite(togo.cost(np.array([4.0, 3.0])))  # inside the wall


def test_a_goal_no_way_reaches_costs_infinity_everywhere_else():
    ring = Obstacle("wall", points=[(4.0, 4.0), (6.0, 4.0), (6.0, 6.0), (4.0, 6.0), (4.0, 4.0)], thickness_m=0.2)
    walled_in = StaticMap.from_obstacles([ring], base=StaticMap.room(10.0, 10.0, 0.1))
    togo = ComfortCostToGo(walled_in, (1.0, 1.0), (5.0, 5.0), np.zeros((0, 3)), sigma=1.0)
    assert not np.isfinite(togo.cost(np.array([1.0, 1.0])))
    assert np.isfinite(togo.cost(np.array([5.0, 5.4])))


def test_a_goal_a_person_stands_at_has_no_way_in():
    # every cell round the goal is within the two radii of the person: the march has no front
    togo = ComfortCostToGo(None, (0.0, 0.0), (4.0, 0.0), np.array([[4.1, 0.0, 0.0]]), sigma=2.0)
    assert not np.isfinite(togo.cost(np.zeros(2)))
    assert togo.cost(np.array([4.0, 0.0])) == 0.0


def test_a_person_makes_the_way_past_their_face_dearer_than_past_their_back():
    # a person at (3, 0) facing +y: passing in front (y > 0) is the SLM's dearer side
    person = np.array([[3.0, 0.0, math.pi / 2]])
    togo = ComfortCostToGo(None, (0.0, 0.0), (6.0, 0.0), person, sigma=4.0)
    front, back = togo.cost(np.array([3.0, 1.2])), togo.cost(np.array([3.0, -1.2]))
    assert front > back > ALPHA_PER_M * 3.0
    assert not np.isfinite(togo.cost(np.array([3.2, 0.0])))  # within the two radii of the person


@settings(max_examples=15, deadline=None)
@given(st.floats(0.0, 8.0), st.floats(0.0, 8.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
def test_the_cost_grows_with_sigma(sigma_a, sigma_b, x, y):
    persons = np.array([[2.0, 0.5, 0.0], [4.0, -0.5, math.pi]])
    low, high = sorted((sigma_a, sigma_b))
    point = np.array([x, y])
    a = ComfortCostToGo(None, (0.0, 0.0), (6.0, 0.0), persons, sigma=low).cost(point)
    b = ComfortCostToGo(None, (0.0, 0.0), (6.0, 0.0), persons, sigma=high).cost(point)
    assert b >= a - 1e-9 or not np.isfinite(a)


def _turn(xy, quarter_turns):
    out = np.asarray(xy, dtype=np.float64)
    for _ in range(quarter_turns):
        out = np.stack([-out[..., 1], out[..., 0]], axis=-1)
    return out


@pytest.mark.parametrize("shift, turns", [((-1000.0, 250.0), 0), ((0.0, 0.0), 1), ((0.0, 0.0), 2),
                                          ((-1000.0, 250.0), 3)])
def test_a_scene_moved_and_turned_has_the_same_cost_to_go_moved(shift, turns):
    # the grid lies on a lattice through the goal, so a quarter turn moves it onto itself
    persons = np.array([[2.031, 0.517, 0.3], [4.173, -0.771, 2.0]])
    robot, goal = np.array([0.013, 0.021]), np.array([6.07, 0.33])
    points = np.array([[1.0, 1.0], [3.0, -1.3], [0.4, 0.2], [5.5, 0.9]])
    here = ComfortCostToGo(None, robot, goal, persons, sigma=4.0).cost(points)
    moved_persons = np.column_stack([_turn(persons[:, :2], turns) + shift, persons[:, 2] + turns * math.pi / 2])
    there = ComfortCostToGo(None, _turn(robot, turns) + shift, _turn(goal, turns) + shift, moved_persons,
                            sigma=4.0).cost(_turn(points, turns) + shift)
    np.testing.assert_allclose(there, here, rtol=0, atol=1e-9)


def test_a_large_grid_is_made_coarser_to_its_cell_limit():
    togo = ComfortCostToGo(None, (0.0, 0.0), (300.0, 200.0), np.zeros((0, 3)), sigma=1.0, max_cells=10_000)
    assert len(togo.xs) * len(togo.ys) <= 10_500 and togo.resolution_m > 2.0  # about the limit
    assert togo.cost(np.zeros(2)) == pytest.approx(ALPHA_PER_M * math.hypot(300.0, 200.0), rel=0.03)


@pytest.mark.parametrize("field,value", [("share_of_best", 0.0), ("share_of_best", 1.5), ("resolution_m", -0.1),
                                         ("margin_m", math.nan), ("rebuild_m", 0.0), ("rebuild_rad", math.inf),
                                         ("max_cells", 3), ("max_cells", 100.5)])
def test_comfort_choice_settings_are_checked(field, value):
    with pytest.raises(ValueError, match=f"ComfortChoice.{field}"):
        ComfortChoice(**{field: value})


# ------------------------------------------------------------------------------ the choice

class _Model:
    """Stands in for an SB3 model with the generalist's spaces."""

    observation_space = gymnasium.spaces.Box(-10, 10, (OBS.size,), np.float32)
    action_space = gymnasium.spaces.Discrete(OBS.n_actions)


LEFT, RIGHT = 3, OBS.task.n_headings - 3  # 54 degrees either side of the goal's direction


class _TwoWays(GeneralistPolicy):
    """An actor that rates a step 54 degrees left of the goal exactly as high as one to the right."""

    def action_probs(self, obs):
        p = np.full(np.shape(obs)[:-1] + (OBS.n_actions,), 0.2 / (OBS.n_actions - 2))
        p[..., [LEFT, RIGHT]] = 0.4
        return p


def _first_move(choice):
    scene = Scenario("face", (0.0, 0.0), (6.0, 0.0), (Person(2.5, 0.0, math.pi / 2),))
    env = SocialNavEnv(scene, sigma=4.0, obs_mode="generalist")
    episode = run_episode(env, _TwoWays(_Model(), OBS, choice=choice), max_steps=1)
    return episode.path[1] - episode.path[0]


def test_between_two_moves_the_actor_rates_alike_it_takes_the_one_behind_the_person():
    # the person ahead faces +y: the cost-to-go sends the robot round their back (y < 0); on its
    # own the actor takes the first of its equal favourites, to the left, past their face
    assert _first_move(ComfortChoice())[1] < 0
    assert _first_move(None)[1] > 0
    assert _first_move(ComfortChoice(share_of_best=1.0))[1] < 0  # both are its best


def test_mirror_moves_that_tie_are_broken_the_same_way_far_off_and_turned():
    # without persons the two favourites end equally far from the goal: their totals tie up to
    # rounding, which differs in a scene far from the origin or turned
    for shift, turns in (((0.0, 0.0), 0), ((-1000.0, 250.0), 0), ((0.0, 0.0), 1), ((-1000.0, 250.0), 3)):
        start, goal = _turn(np.array([0.3, 0.1]), turns) + shift, _turn(np.array([6.3, 0.1]), turns) + shift
        env = SocialNavEnv(Scenario("tie", tuple(start), tuple(goal), ()), sigma=4.0, obs_mode="generalist")
        step = run_episode(env, _TwoWays(_Model(), OBS), max_steps=1).path[1] - start
        np.testing.assert_allclose(step, _turn(np.array([math.cos(0.3 * math.pi), math.sin(0.3 * math.pi)]) * 0.45,
                                               turns), atol=1e-9)


def test_among_walking_persons_it_changes_nothing():
    scene = Scenario("walk", (0.0, 0.0), (6.0, 0.0), (Person(2.5, -2.0, math.pi / 2, 0.0, 0.6),),
                     crowd=CrowdParams(model="constant_velocity"))
    env = SocialNavEnv(scene, sigma=4.0, obs_mode="generalist")
    paths = [run_episode(env, _TwoWays(_Model(), OBS, choice=c), max_steps=8).path for c in (ComfortChoice(), None)]
    np.testing.assert_array_equal(*paths)
    # the same person standing there changes the way
    still = SocialNavEnv(Scenario("still", (0.0, 0.0), (6.0, 0.0), (Person(2.5, -2.0, math.pi / 2),)), sigma=4.0,
                         obs_mode="generalist")
    chosen, own = (run_episode(still, _TwoWays(_Model(), OBS, choice=c), max_steps=8).path
                   for c in (ComfortChoice(), None))
    assert chosen.shape != own.shape or np.abs(chosen - own).max() > 0.1


def test_persons_at_rest_whom_the_crowd_may_set_walking_leave_the_actors_move():
    # a CrowdNav-style crossing starts with everyone at rest: they walk off at the first step
    person = (Person(2.5, 0.0, math.pi / 2),)
    paths = []
    for crowd, choice in ((CrowdParams(model="orca"), ComfortChoice()), (CrowdParams(model="orca"), None),
                          (CrowdParams(), ComfortChoice()), (CrowdParams(), None)):
        env = SocialNavEnv(Scenario("rest", (0.0, 0.0), (6.0, 0.0), person, crowd=crowd), sigma=4.0,
                           obs_mode="generalist")
        paths.append(run_episode(env, _TwoWays(_Model(), OBS, choice=choice), max_steps=1).path)
    np.testing.assert_array_equal(paths[0], paths[1])
    assert np.abs(paths[2] - paths[3]).max() > 0.1  # the same person standing for good: the choice acts


def test_the_cost_to_go_is_kept_while_the_persons_only_jitter_and_made_anew_when_they_move():
    policy = _TwoWays(_Model(), OBS)
    stepper = StepPolicy(policy)
    persons = np.array([[2.5, 0.0, math.pi / 2], [4.0, 1.5, 0.0]])

    def made(people, sigma=4.0):
        _, own, _ = stepper.model_env((0.0, 0.0), (6.0, 0.0), people, sigma, role="step")
        return own._cost_to_go()

    first = made(persons)
    assert first is not None
    assert made(persons + [0.02, -0.02, 0.05]) is first
    moved = persons.copy()
    moved[1, :2] += 0.5
    assert made(moved) is not first
    turned = persons.copy()
    turned[0, 2] += 1.0
    assert made(turned) is not made(persons)
    again = made(persons)
    assert made(persons, sigma=8.0) is not again
