"""The ROS-free logic behind the nodes: greedy step policy, step chaining (full and half steps,
stays), costmap grid, person tracks, map updates, stub simulation, throttling and model-file
errors."""

import math
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlslm_ros.core.generalist import PolicyLoadError, load_policy
from rlslm_ros.core.lookahead import GreedySLMPolicy
from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.policy import StepPolicy
from rlslm_ros.core.resources import default_scenario_path
from rlslm_ros.core.scenario import Person, Room, Scenario, load_scenario
from rlslm_ros.core.slm import discomfort
from rlslm_ros.core.world import Obstacle, StaticMap
from rlslm_ros.node_logic.costmap import CellHeading, GridSpec, agent_heading, compute_field
from rlslm_ros.node_logic.stepper import StepEvent, StepKind, StepTracker
from rlslm_ros.node_logic.stub_sim import PersonsSim, RobotSim
from rlslm_ros.node_logic.throttle import Throttle

TASK = TaskParams()
L = TASK.step_length_m
NOBODY = np.zeros((0, 3))


ROOM_MAP = Room(15.0, 15.0).to_map()


def greedy(world=None, **options):
    """The greedy lookahead as the nodes call it (free space unless a map is given)."""
    return StepPolicy(GreedySLMPolicy(**options), world=world)


def is_discrete(yaw):
    k = yaw / (2 * math.pi) * TASK.n_headings
    return abs(k - round(k)) < 1e-9


# --- greedy policy ------------------------------------------------------------------------

def test_free_space_heads_straight_for_the_goal():
    policy = greedy()
    # goal due +y: heading index 5 of 20 (pi/2)
    assert policy.next_yaw(np.array([5.0, 5.0]), 0.0, np.array([5.0, 10.0]), NOBODY, 0.5) == pytest.approx(math.pi / 2)


def test_one_step_value_matches_the_reward_by_hand():
    policy = GreedySLMPolicy(horizon=1)
    xy, goal = np.array([5.0, 5.0]), np.array([10.0, 5.0])
    persons = np.array([[6.0, 5.5, math.pi]])
    values = policy.sequence_values(xy, goal, persons, 0.5)
    # heading 0 (+x): progress exactly 1, energy -1, social -0.5 * R_s at (5.45, 5) heading 0
    r_s = float(discomfort(np.array([5.45, 5.0]), 0.0, persons))
    assert values[0] == pytest.approx(1.0 - 1.0 - 0.5 * r_s, rel=1e-12)


def test_never_steps_into_a_wall():
    wall = Obstacle("wall", points=((5.0, 3.0), (5.0, 7.0)), thickness_m=0.1)
    world = StaticMap.from_obstacles([wall], base=ROOM_MAP)
    start, goal = np.array([4.5, 5.0]), np.array([6.0, 5.0])
    # free space: straight through where the wall would be
    assert greedy().next_yaw(start, 0.0, goal, NOBODY, 0.5) == pytest.approx(0.0)
    length, yaw = greedy(world).next_step(start, 0.0, goal, NOBODY, 0.5)
    end = start + length * np.array([math.cos(yaw), math.sin(yaw)])
    assert length > 0 and bool(world.segments_free(start, end, TASK.robot_radius_m))


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.5, 14.5), st.floats(0.5, 14.5), st.floats(0.5, 14.5), st.floats(0.5, 14.5),
    st.lists(st.tuples(st.floats(0, 15), st.floats(0, 15), st.floats(-4, 4)), max_size=4),
    st.floats(0.0, 5.0),
)
def test_heading_is_always_discrete_and_finite(rx, ry, gx, gy, persons, sigma):
    yaw = greedy().next_yaw(np.array([rx, ry]), 0.0, np.array([gx, gy]), np.array(persons).reshape(-1, 3), sigma)
    assert math.isfinite(yaw) and is_discrete(yaw)


def test_default_scenario_passes_behind_the_person():
    s = load_scenario(default_scenario_path())
    path = greedy(s.static_map).rollout(np.array(s.start), np.array(s.goal), s.persons_array(), 0.5, 200)
    assert np.allclose(path[-1], s.goal)
    steps = np.linalg.norm(np.diff(path[:-1], axis=0), axis=1)
    np.testing.assert_allclose(steps, L, atol=1e-12)
    px, py, pyaw = s.persons_array()[0]
    facing = np.array([math.cos(pyaw), math.sin(pyaw)])
    closest = path[np.argmin(np.linalg.norm(path - [px, py], axis=1))]
    assert np.dot(closest - [px, py], facing) < 0, "the closest approach must be behind the person"
    smooth = greedy(s.static_map).predicted_path(np.array(s.start), 0.0, np.array(s.goal), s.persons_array(), 0.5, 200)
    assert np.allclose(smooth[0], s.start) and np.allclose(smooth[-1], s.goal)


def test_horizon_is_bounded():
    with pytest.raises(ValueError, match="horizon"):
        GreedySLMPolicy(horizon=4)


# --- model files --------------------------------------------------------------------------

def test_model_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_policy(tmp_path / "nope.zip")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(PolicyLoadError, match="not a zip"):
        load_policy(junk)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(PolicyLoadError, match="not a Stable-Baselines3 model"):
        load_policy(other)


# --- step chaining ------------------------------------------------------------------------

class _Recorder(GreedySLMPolicy):
    """The greedy lookahead, recording which episode calls the adapter makes on which copy."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[tuple[int, str]] = []  # shared by the adapter's shallow copies

    def reset(self, env):
        self.calls.append((id(self), "reset"))
        super().reset(env)

    def resume(self, env):
        self.calls.append((id(self), "resume"))
        super().reset(env)


def test_steps_toward_one_goal_resume_one_episode_and_plans_start_their_own():
    recorder = _Recorder()
    stepper = StepPolicy(recorder)
    goal, other = np.array([8.0, 0.0]), np.array([0.0, 8.0])
    for x in (0.0, 0.45, 0.9):
        stepper.next_step(np.array([x, 0.0]), 0.0, goal, NOBODY, 1.0)
    stepper.predicted_path(np.array([0.9, 0.0]), 0.0, goal, NOBODY, 1.0, 5)
    stepper.next_step(np.array([1.35, 0.0]), 0.0, goal, NOBODY, 1.0)
    stepper.next_step(np.array([1.35, 0.0]), 0.0, other, NOBODY, 1.0)
    step_policy, plan_policy = stepper._local.step[1], stepper._local.plan[1]
    assert [c for i, c in recorder.calls if i == id(step_policy)] == ["reset", "resume", "resume", "resume", "reset"]
    assert [c for i, c in recorder.calls if i == id(plan_policy)] == ["reset"]
    with pytest.raises(ValueError, match="role"):
        stepper.model_env(np.zeros(2), goal, NOBODY, 1.0, role="other")


def test_the_warm_up_decides_aside_and_leaves_the_episode_under_way_alone():
    recorder = _Recorder()
    recorder.warm_ups = 0

    def own_warm_up():
        recorder.warm_ups += 1

    recorder.warm_up = own_warm_up
    stepper = StepPolicy(recorder)
    goal = np.array([8.0, 0.0])
    first = stepper.next_step(np.zeros(2), 0.0, goal, NOBODY, 1.0)
    assert stepper.warm_up() >= 0.0 and recorder.warm_ups == 1
    # the warm-up's two decisions are an episode of its own on a copy; the steps toward the goal resume
    calls = [c for _, c in recorder.calls]
    assert calls == ["reset", "reset", "resume"]
    assert stepper.next_step(np.array([first[0] * math.cos(first[1]), first[0] * math.sin(first[1])]), 0.0,
                             goal, NOBODY, 1.0)[0] > 0
    assert recorder.calls[-1] == (id(stepper._local.step[1]), "resume")


def test_steps_chain_exactly_one_step_apart_and_stop_at_the_goal():
    tracker = StepTracker(greedy())
    tracker.set_goal(5.0, 7.0)
    tracker.set_persons(NOBODY)
    assert tracker.update(0.5).event is StepEvent.NONE  # no robot pose yet
    tracker.set_robot(5.0, 5.0, 0.0)
    steps, events = [], []
    for _ in range(20):
        out = tracker.update(0.5)
        events.append(out.event)
        if out.event is StepEvent.STEP:
            steps.append(out.step)
            tracker.set_robot(out.step[0] + 0.01, out.step[1], out.step[2])  # within tolerance
        elif out.event is StepEvent.GOAL_REACHED:
            break
    assert events[-1] is StepEvent.GOAL_REACHED
    xy = np.array([s[:2] for s in steps])
    # 2 m to go: four full steps (1.8 m), then the final 0.2 m step onto the goal
    np.testing.assert_allclose(np.diff(np.vstack([[5.0, 5.0], xy]), axis=0)[:4], [[0, L]] * 4, atol=1e-12)
    np.testing.assert_allclose(xy[-1], [5.0, 7.0])
    assert tracker.update(0.5).event is StepEvent.NONE  # silent after the goal


def test_nothing_new_until_the_step_is_reached_unless_persons_change():
    tracker = StepTracker(greedy())
    tracker.set_goal(10.0, 5.0)
    tracker.set_persons(NOBODY)
    tracker.set_robot(5.0, 5.0, 0.0)
    first = tracker.update(0.5)
    assert first.event is StepEvent.STEP
    tracker.set_robot(5.2, 5.0, 0.0)  # on the way
    assert tracker.update(0.5).event is StepEvent.NONE
    tracker.set_persons(np.array([[5.5, 5.0, math.pi]]))  # someone steps onto the pending step
    rechosen = tracker.update(0.5)
    assert rechosen.event is StepEvent.STEP and rechosen.step != first.step
    assert math.dist(rechosen.step[:2], (5.0, 5.0)) == pytest.approx(L)  # same origin


class ScriptedPolicy:
    """A StepPolicy stand-in: returns the scripted (length, yaw) moves in turn, and records its calls."""

    def __init__(self, *moves):
        self.moves, self.calls = list(moves), []

    def next_step(self, robot_xy, robot_yaw, goal_xy, persons, sigma):
        self.calls.append((tuple(robot_xy), robot_yaw, np.array(persons)))
        return self.moves.pop(0) if len(self.moves) > 1 else self.moves[0]


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_stay_holds_at_the_robot_for_one_step_duration_then_the_next_move_comes():
    clock = Clock()
    policy = ScriptedPolicy((0.0, 0.3), (L, 0.0))
    tracker = StepTracker(policy, clock=clock)
    tracker.set_goal(10.0, 5.0)
    tracker.set_persons(NOBODY)
    tracker.set_robot(5.0, 5.0, 0.7)
    stay = tracker.update(0.5)
    # a stay: a step goal at the robot's own position, oriented as the robot
    assert stay.event is StepEvent.STEP and stay.kind is StepKind.STAY and stay.step == (5.0, 5.0, 0.7)
    assert tracker.update(0.5).event is StepEvent.NONE  # the robot is on it, but a stay lasts a step duration
    clock.now += 0.5 * TASK.step_time_s
    assert not tracker.stay_due and tracker.update(0.5).event is StepEvent.NONE
    clock.now += 0.5 * TASK.step_time_s
    assert tracker.stay_due
    step = tracker.update(0.5)  # the robot never moved: the next move from the same origin
    assert step.event is StepEvent.STEP and step.kind is StepKind.FULL and step.step == pytest.approx((5.45, 5.0, 0.0))
    assert len(policy.calls) == 2 and policy.calls[1][0] == (5.0, 5.0)
    assert not tracker.stay_due


def test_a_stay_after_chained_steps_stays_on_the_chain_and_persons_cut_it_short():
    clock = Clock()
    policy = ScriptedPolicy((L, 0.0), (0.0, 0.0), (0.0, 0.0), (L, math.pi / 2))
    tracker = StepTracker(policy, clock=clock)
    tracker.set_goal(10.0, 5.0)
    tracker.set_persons(NOBODY)
    tracker.set_robot(5.0, 5.0, 0.0)
    first = tracker.update(0.5)
    tracker.set_robot(5.46, 5.01, 0.0)  # within step_tolerance_m of the step goal
    stay = tracker.update(0.5)
    assert stay.kind is StepKind.STAY and stay.step[:2] == pytest.approx(first.step[:2])  # the chain point
    # persons changing during a stay re-choose it at once; a stay again changes nothing
    tracker.set_persons(np.array([[8.0, 8.0, 0.0]]))
    assert tracker.update(0.5).event is StepEvent.NONE
    tracker.set_persons(np.array([[8.0, 7.0, 0.0]]))
    side = tracker.update(0.5)
    assert side.kind is StepKind.FULL and side.step == pytest.approx((5.45, 5.45, math.pi / 2))


def test_a_half_step_is_chained_like_a_full_step():
    half = 0.5 * L
    tracker = StepTracker(ScriptedPolicy((half, 0.0), (L, 0.0)))
    tracker.set_goal(10.0, 5.0)
    tracker.set_persons(NOBODY)
    tracker.set_robot(5.0, 5.0, 0.0)
    out = tracker.update(0.5)
    assert out.kind is StepKind.HALF and out.step == pytest.approx((5.0 + half, 5.0, 0.0))
    tracker.set_robot(5.1, 5.0, 0.0)  # on the way
    assert tracker.update(0.5).event is StepEvent.NONE
    tracker.set_robot(5.0 + half + 0.02, 5.0, 0.0)
    nxt = tracker.update(0.5)
    assert nxt.kind is StepKind.FULL and nxt.step == pytest.approx((5.0 + half + L, 5.0, 0.0))  # from the half step


def test_walking_persons_reach_the_policy_with_their_velocities_and_a_map_change_rechooses():
    policy = ScriptedPolicy((L, 0.0), (L, 0.1 * math.pi))
    tracker = StepTracker(policy)
    tracker.set_goal(10.0, 5.0)
    tracker.set_persons(np.array([[8.0, 3.0, 1.57, 0.0, 1.0]]))
    tracker.set_robot(5.0, 5.0, 0.0)
    tracker.update(0.5)
    np.testing.assert_array_equal(policy.calls[0][2], [[8.0, 3.0, 1.57, 0.0, 1.0]])
    assert tracker.update(0.5).event is StepEvent.NONE
    tracker.rechoose()  # as after a new map
    out = tracker.update(0.5)
    assert out.event is StepEvent.STEP and out.step[2] == pytest.approx(0.1 * math.pi)
    with pytest.raises(ValueError, match="shape"):
        tracker.set_persons(np.zeros((2, 4)))


# --- costmap grid and heading modes -------------------------------------------------------

def test_grid_geometry_and_rolling_window():
    spec = GridSpec.from_size(0.0, 0.0, 15.0, 15.0, 0.05)
    assert (spec.width_cells, spec.height_cells) == (300, 300)
    assert spec.xs()[0] == pytest.approx(0.025) and spec.ys()[-1] == pytest.approx(14.975)
    rolled = GridSpec.from_size(0.0, 0.0, 4.0, 4.0, 0.05).centred_on(7.01, 3.0)
    assert rolled.origin_x_m == pytest.approx(5.0) and rolled.origin_y_m == pytest.approx(1.0)
    with pytest.raises(ValueError, match="exceed"):
        GridSpec.from_size(0.0, 0.0, 1000.0, 1000.0, 0.01)


def test_heading_modes_and_fallbacks():
    assert agent_heading("goal", (3.0, 4.0), 1.0, 0.0) == CellHeading("goal", face_point_xy=(3.0, 4.0))
    assert agent_heading("goal", None, 1.0, 0.0) == CellHeading("robot_yaw", yaw_rad=1.0)
    assert agent_heading("goal", None, None, 0.3) == CellHeading("fixed", yaw_rad=0.3)
    assert agent_heading("fixed", (3.0, 4.0), 1.0, 0.3) == CellHeading("fixed", yaw_rad=0.3)
    with pytest.raises(ValueError, match="heading_mode"):
        agent_heading("north", None, None, 0.0)


def test_field_saturates_at_the_person_and_rows_run_along_y():
    spec = GridSpec.from_size(0.0, 0.0, 4.0, 3.0, 0.1)
    field = compute_field(spec, np.array([[2.05, 1.05, 0.0]]), CellHeading("fixed", yaw_rad=0.0))
    assert field.shape == (30, 40)
    assert field[10, 20] == pytest.approx(1.0)  # the cell centred on the person saturates
    assert field[29, 0] < 0.05 and field[10, 39] > field[10, 0]  # in front (+x) > behind


# --- stub simulation ----------------------------------------------------------------------

def test_persons_move_at_constant_velocity_and_bounce():
    s = Scenario("m", (1.0, 1.0), (5.0, 5.0), (Person(13.0, 5.0, 0.0, vx=1.0), Person(3.0, 3.0, 1.0)), Room(15.0, 15.0))
    sim = PersonsSim(s)
    np.testing.assert_allclose(sim.at(1.0)[0], [14.0, 5.0, 0.0])
    # 2 m out, 2 m back. The walls reach PersonsSim as the map's outline simplified to half a cell
    # (StaticMap.obstacle_polygons), a few centimetres and a fraction of a degree off the room.
    np.testing.assert_allclose(sim.at(4.0)[0], [13.0, 5.0, math.pi], atol=0.05)
    np.testing.assert_allclose(sim.at(4.0)[1], [3.0, 3.0, 1.0])  # standing still keeps its yaw


def test_orca_crowd_walks_to_its_goals_and_keeps_out_of_the_walls():
    from rlslm_ros.core.people.motion import CrowdParams

    persons = (Person(2.0, 2.0, 0.0, goal=(8.0, 2.0)), Person(8.0, 2.2, math.pi, goal=(2.0, 2.2)))
    s = Scenario("orca", (1.0, 4.0), (9.0, 4.0), persons, Room(10.0, 5.0),
                 crowd=CrowdParams(model="orca", preferred_speed_mps=0.8))
    sim = PersonsSim(s)
    states = np.array([sim.state_at(t) for t in np.arange(0.0, 12.0, 0.25)])
    assert np.hypot(*states[4, 0, 3:5]) == pytest.approx(0.8, abs=0.1)  # walking at the preferred speed
    np.testing.assert_allclose(states[-1, :, :2], [[8.0, 2.0], [2.0, 2.2]], atol=0.1)  # arrived
    gaps = np.linalg.norm(states[:, 0, :2] - states[:, 1, :2], axis=1)
    assert gaps.min() >= 2 * s.crowd.person_radius_m - 0.02  # they passed each other (ORCA)
    assert np.all(s.static_map.clearance_m(states[:, :, :2]) > 0.0)


def test_robot_moves_at_bounded_speed_and_lands_exactly():
    robot = RobotSim(0.0, 0.0, 0.0, speed_mps=1.0)
    robot.set_target(0.45, 0.0)
    robot.advance(0.2)
    assert robot.x_m == pytest.approx(0.2)
    robot.advance(1.0)
    assert (robot.x_m, robot.y_m) == (0.45, 0.0)


def test_throttle_counts_suppressed_messages():
    now = [0.0]
    throttle = Throttle(2.0, clock=lambda: now[0])
    assert throttle("a", "bad") == "bad"
    now[0] = 1.0
    assert throttle("a", "bad") is None
    assert throttle("b", "other") == "other"
    now[0] = 2.5
    assert throttle("a", "bad") == "bad (+1 similar in the last 2.5 s)"
