"""The randomised scene distribution of the generalist: valid, seeded, held out."""

import math

import numpy as np
import pytest

from rlslm_ros.core.random_scenes import EVAL_SEEDS, TRAIN_SEEDS, SceneConfig, SceneSampler, random_scene, scene_suite


def test_scenes_are_valid_and_deterministic():
    scenes = [random_scene(s) for s in range(300)]
    for sc in scenes:
        sc.validate()
        assert sc.straight_distance_m >= 5.0
    assert random_scene(17) == random_scene(17)
    assert random_scene(17) != random_scene(18)


def test_person_counts_cover_zero_to_eight_and_groups_appear():
    scenes = [random_scene(s) for s in range(400)]
    counts = np.bincount([len(sc.persons) for sc in scenes], minlength=9)
    assert counts.size == 9 and np.all(counts > 0)
    # Facing pairs: two persons facing each other exactly (yaws differ by pi, each faces the other).
    def faces(p, q):
        return math.cos(math.atan2(q.y - p.y, q.x - p.x) - p.yaw) > 0.999
    pairs = sum(any(faces(p, q) and faces(q, p) for i, p in enumerate(sc.persons) for q in sc.persons[i + 1:])
                for sc in scenes)
    assert pairs > 40


def test_many_persons_stand_near_the_line():
    near = total = 0
    for sc in (random_scene(s) for s in range(200)):
        a, b = np.array(sc.start), np.array(sc.goal)
        u = (b - a) / np.linalg.norm(b - a)
        for p in sc.persons:
            rel = np.array([p.x, p.y]) - a
            near += abs(rel[0] * u[1] - rel[1] * u[0]) < 1.5
            total += 1
    assert near / total > 0.5


def test_persons_keep_clear_of_start_goal_and_walls():
    cfg = SceneConfig()
    for sc in (random_scene(s) for s in range(200)):
        for p in sc.persons:
            assert math.dist((p.x, p.y), sc.start) >= cfg.endpoint_clearance_m
            assert math.dist((p.x, p.y), sc.goal) >= cfg.endpoint_clearance_m
            assert cfg.wall_margin_m <= p.x <= 15 - cfg.wall_margin_m


def test_training_sampler_never_draws_evaluation_seeds():
    assert TRAIN_SEEDS.stop <= EVAL_SEEDS.start
    sampler = SceneSampler()
    rng = np.random.default_rng(0)
    names = {sampler(rng).name for _ in range(50)}
    eval_names = {sc.name for sc in scene_suite(50)}
    assert not names & eval_names
    assert all(int(n.split("_")[1]) in EVAL_SEEDS for n in eval_names)
    with pytest.raises(ValueError, match="overlap"):
        SceneSampler(seeds=range(EVAL_SEEDS.start - 5, EVAL_SEEDS.start + 5))


def test_hrsc_like_share_mixes_in_persons_on_the_line_facing_across():
    mixed = SceneConfig(hrsc_like_share=0.3)
    seeds = range(600)
    hrsc_like, sides = 0, set()
    for seed in seeds:
        scene = random_scene(seed, mixed)
        if not scene.description.startswith("HRSC-like"):
            # The share draws from its own stream: every other scene is the one share 0 gives.
            assert scene == random_scene(seed)
            continue
        hrsc_like += 1
        (p,) = scene.persons
        start, goal = np.array(scene.start), np.array(scene.goal)
        unit = (goal - start) / np.linalg.norm(goal - start)
        rel = np.array([p.x, p.y]) - start
        assert abs(rel[0] * unit[1] - rel[1] * unit[0]) < 1e-9  # on the line
        assert 0.3 <= rel @ unit / np.linalg.norm(goal - start) <= 0.7
        off = math.atan2(math.sin(p.yaw - math.atan2(unit[1], unit[0])), math.cos(p.yaw - math.atan2(unit[1], unit[0])))
        assert math.radians(30.0) < abs(off) < math.radians(150.0)
        sides.add(off > 0)
    # Binomial(600, 0.3): mean 180, sd 11.
    assert 140 <= hrsc_like <= 220 and sides == {True, False}
