"""The bundled generalist on fixed scenes, end to end: arrives, keeps clear, passes behind."""

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from rlslm_ros.core.buildings import building_scene
from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.metrics import evaluate_path
from rlslm_ros.core.model_files import GENERALIST_FORMAT, manifest_path
from rlslm_ros.core.params import DEFAULT_SIGMA, TaskParams
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.random_scenes import EVAL_SEEDS, random_scene
from rlslm_ros.core.resources import DEFAULT_MODEL, default_scenario_path, resource_path
from rlslm_ros.core.scenario import Person, Room, Scenario, load_scenario, load_scenarios
from rlslm_ros.evaluation.suites import parse_suite
from rlslm_ros.planning.follower import OraclePolicy
from rlslm_ros.planning.scoring import measure_episode, run_policy, run_scene

MODEL = resource_path(DEFAULT_MODEL)


@pytest.fixture(scope="module")
def policy() -> GeneralistPolicy:
    return GeneralistPolicy.load(MODEL)


def test_bundled_model_is_small_and_documented():
    assert MODEL.stat().st_size < 5 * 1024 * 1024
    manifest = json.loads(manifest_path(MODEL).read_text())
    assert manifest["format"] == GENERALIST_FORMAT
    for key in ("command", "seed", "wall_time_s", "package_version", "config"):
        assert key in manifest, key
    assert manifest["command"].startswith("rlslm-train --generalist")


def crossing(angle_deg: float, facing_offset_deg: float) -> Scenario:
    """A 10 m line at ``angle_deg`` with one person at its middle facing across it."""
    a = math.radians(angle_deg)
    mid = np.array([7.5, 7.5])
    u = np.array([math.cos(a), math.sin(a)])
    start, goal = mid - 5 * u, mid + 5 * u
    yaw = a + math.radians(facing_offset_deg)
    return Scenario(f"cross_{int(angle_deg)}_{int(facing_offset_deg)}", tuple(start), tuple(goal),
                    (Person(7.5, 7.5, yaw),)).validate()


SCENES = [load_scenario(default_scenario_path())] + [
    crossing(angle, offset) for angle in (0, 45, 100, 200, 290) for offset in (90, -90, 120)
]


# Of these 16 scenes the bundled model passes in front of the person in two at sigma 0.5
# (cross_45_120 and the default scene) and one at sigma 1 (the default scene), where the oracle
# passes behind: near-ties are where imitation errs, as on HRSC. At the default sigma 2 the
# default scene is passed behind (test_sigma_trades_comfort_for_length).
MAX_FRONT_PASSES = 2


@pytest.mark.parametrize("sigma", [0.5, 1.0])
def test_arrives_clear_of_the_person_and_mostly_behind_them(policy, sigma):
    in_front = []
    for scene in SCENES:
        path, reason = run_policy(policy, scene, sigma)
        m = evaluate_path(path, scene, sigma=sigma, resample=False)
        assert reason == "goal", scene.name
        assert m.min_distance_m >= 0.45, scene.name
        assert m.mld_m >= 0.3, scene.name  # it detours rather than brushing past
        assert m.pass_side in (("behind",), ("front",)), (scene.name, m.pass_side)
        if m.pass_side != ("behind",):
            in_front.append(scene.name)
    assert len(in_front) <= MAX_FRONT_PASSES, in_front


def test_example_scenes_succeed_without_intrusion(policy):
    for scene in load_scenarios(resource_path("config/scenarios/examples.yaml")):
        path, reason = run_policy(policy, scene, 1.0)
        assert reason == "goal", scene.name
        assert evaluate_path(path, scene, sigma=1.0, resample=False).min_distance_m >= 0.45, scene.name


def test_sigma_trades_comfort_for_length(policy):
    scene = load_scenario(default_scenario_path())
    results = {s: evaluate_path(run_policy(policy, scene, s)[0], scene, sigma=s, resample=False) for s in (0.0, 2.0)}
    assert results[2.0].discomfort < results[0.0].discomfort
    assert results[2.0].path_length_m >= results[0.0].path_length_m - 1e-9
    assert results[2.0].mld_m > results[0.0].mld_m
    assert results[DEFAULT_SIGMA].pass_side == ("behind",)  # what make run shows


def test_larger_sigma_trades_length_for_comfort(policy):
    # The model covers sigma up to 24: on the default scene the detour widens, discomfort falls
    # and the path lengthens as sigma grows (measured: MLD 1.1 m at 0.5, 2.5 m at 16).
    scene = load_scenario(default_scenario_path())
    runs = {}
    for sigma in (0.5, 16.0):
        path, reason = run_policy(policy, scene, sigma)
        assert reason == "goal"
        runs[sigma] = evaluate_path(path, scene, sigma=sigma, resample=False)
    low, high = runs[0.5], runs[16.0]
    assert high.mld_m > low.mld_m + 0.5 and high.min_distance_m > low.min_distance_m
    assert high.discomfort < 0.8 * low.discomfort and high.path_length_ratio > low.path_length_ratio
    assert policy.max_sigma == 24.0


def _turned(path: np.ndarray, dx: float, dy: float, quarter_turns: int) -> np.ndarray:
    out = np.array(path)
    for _ in range(quarter_turns):
        out = np.stack([-out[:, 1], out[:, 0]], axis=1)
    return out + [dx, dy]


BUILDINGS = [building_scene(EVAL_SEEDS.start + i, kind) for i, kind in
             enumerate(("corridor", "doorway", "office", "lobby", "room_near_walls"))]


@pytest.mark.parametrize("scene", BUILDINGS, ids=[s.name for s in BUILDINGS])
def test_moved_and_turned_buildings_give_the_same_paths(policy, scene):
    # The same episode, moved and turned, whatever its outcome (the doorway scene here ends at the
    # step limit: building success is measured in docs/results.md, not asserted per scene).
    path, reason = run_policy(policy, scene, 2.0)
    assert np.all(scene.static_map.clearance_m(path) >= 0.3 - 1e-6)  # never touches a wall
    for dx, dy, turns in ((-1000.0, 250.0, 0), (-1000.0, 250.0, 1), (0.0, 0.0, 2)):
        moved, moved_reason = run_policy(policy, scene.transformed(dx, dy, turns), 2.0)
        assert moved_reason == reason
        np.testing.assert_allclose(moved, _turned(path, dx, dy, turns), atol=1e-6)


def test_most_of_these_buildings_succeed(policy):
    reasons = [run_policy(policy, scene, 2.0)[1] for scene in BUILDINGS]
    assert reasons.count("goal") >= len(BUILDINGS) - 1, reasons


@pytest.mark.parametrize("sigma", [0.0, 24.0])
def test_endpoints_against_the_walls_of_the_paper_room(policy, sigma):
    # start and goal 0.35 m from the walls (the robot's radius is 0.3 m), a person between them
    scene = Scenario("walls", (0.35, 0.35), (14.65, 7.0), (Person(7.5, 3.5, 2.0),), room=Room()).validate()
    path, reason = run_policy(policy, scene, sigma)
    assert reason == "goal"
    assert np.all(scene.static_map.clearance_m(path) >= 0.3 - 1e-6)


def test_waits_or_gives_way_to_a_walker_who_crosses(policy):
    # A person walks across the robot's line at 1 m/s and would meet it in the middle.
    scene = Scenario("crossing_walker", (0.0, 0.0), (8.0, 0.0), (Person(4.0, -4.0, math.pi / 2, 0.0, 1.0, (4.0, 6.0)),),
                     crowd=CrowdParams(model="constant_velocity"))
    episode, _ = run_scene(policy, scene, 2.0)
    assert episode.reason == "goal"
    gaps = np.linalg.norm(episode.persons_path[:, 0, :2] - episode.path, axis=1)
    assert gaps.min() >= 0.6


def test_crosses_the_crowdnav_circle_without_touching_the_walkers(policy):
    # Five ORCA walkers who do not see the robot, all crossing the circle's centre: the shield's
    # walker lookahead keeps the robot out of their way (the one-step shield alone touched 6 of these 60).
    suite = parse_suite("crowdnav_circle:60")
    task = dataclasses.replace(TaskParams(), max_steps=suite.max_steps)
    reasons = [run_scene(policy, scene, 0.5, task=task)[0].reason for scene in suite.scenarios]
    assert reasons.count("collision_person") <= 3, reasons
    assert reasons.count("goal") >= 57, reasons


@pytest.mark.parametrize("sigma", [0.5, 2.0])
def test_rooms_with_endpoints_at_the_walls_all_succeed(policy, sigma):
    # these rooms put people between the walls and the endpoints; without the standing-person
    # rules the robot waited or went back and forth in front of a gap in 2 of these 25 rooms at
    # sigma 0.5 and in 1 at sigma 2
    reasons = [run_scene(policy, scene, sigma)[0].reason for scene in parse_suite("near_walls:25").scenarios]
    assert reasons.count("goal") == len(reasons), reasons


@pytest.mark.parametrize("seed,kind", [(EVAL_SEEDS.start + 130, "lobby"), (EVAL_SEEDS.start + 230, None)],
                         ids=["lobby", "free_space"])
def test_takes_the_detour_where_standing_people_hold_it_back(policy, seed, kind):
    # Standing people block the way to the goal in these scenes: without the detour and the
    # comfort choice the robot searched in front of them for 265 steps in the lobby and 289 in
    # free space. Either one alone takes it round them.
    scene = building_scene(seed, kind) if kind else random_scene(seed)
    episode, _ = run_scene(policy, scene, 2.0)
    assert episode.reason == "goal" and episode.steps <= 80, (episode.reason, episode.steps)
    searching = copy.copy(policy)
    searching.detour = None
    episode, _ = run_scene(searching, scene, 2.0)
    assert episode.reason == "goal" and episode.steps <= 80, (episode.reason, episode.steps)
    searching.choice = None
    assert run_scene(searching, scene, 2.0, task=dataclasses.replace(TaskParams(), max_steps=150))[0].steps == 150


@pytest.mark.parametrize("seed", [EVAL_SEEDS.start + 130, EVAL_SEEDS.start + 196])
def test_at_sigma_8_the_comfort_choice_takes_the_oracles_way_round_a_lobbys_groups(policy, seed):
    # On its own the actor threads between the persons and the pillars (1.7-1.9x the oracle's
    # cost in these two lobbies); the comfort cost-to-go sees the whole lobby and goes wide.
    scene = building_scene(seed, "lobby")
    oracle_episode, oracle_env = run_scene(OraclePolicy(), scene, 8.0, obs_mode=policy.obs_mode)
    oracle_cost = measure_episode(oracle_episode, oracle_env, 8.0).cost
    episode, env = run_scene(policy, scene, 8.0)
    assert episode.reason == "goal"
    assert measure_episode(episode, env, 8.0).cost <= 1.1 * oracle_cost
    alone = copy.copy(policy)
    alone.choice = None
    episode, env = run_scene(alone, scene, 8.0)
    assert measure_episode(episode, env, 8.0).cost >= 1.5 * oracle_cost
