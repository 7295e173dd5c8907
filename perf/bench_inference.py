"""Benchmark: one decision of the bundled generalist on a 400 x 400 map among 10 walking persons
and among 10 standing ones, the geodesic distance field of that map for a new goal, and the
comfort cost-to-go for a new goal among the standing persons, each against a reference measured
in the same run.

A decision is what ``policy_node`` does per step: :meth:`rlslm_ros.core.policy.StepPolicy.next_step`
(the model environment reset to the robot, the goal and the tracked persons; the observation with
its map ray cast and SLM probes against the predicted persons; the actor, evaluated by its numpy
copy; the shield). The persons move a little between calls, as tracks do. Its parts are timed
alone too, the actor with the shield beside the actor with the one-step shield only (what the
walker lookahead costs). The reference is the actor's forward pass in torch (one thread), so
``decision / torch actor`` compares across machines.

Among standing persons a decision also takes its move from the comfort cost-to-go
(:class:`rlslm_ros.core.cost_to_go.ComfortChoice`); the persons' 2 cm jitter stays below its
rebuild distance, so these decisions reuse one cost-to-go, which is made once per goal and timed
on its own.

The geodesic field is :class:`rlslm_ros.core.world.GeodesicField` for a new goal on the map (the
clearance tables exist already, as in a node); its reference is scipy's exact Euclidean distance
transform of the same grid. The comfort cost-to-go is timed against the same reference.

Pinned to one core, one torch thread. Targets: decision p50 <= 1 ms and geodesic field p50 <= 50 ms
on a quiet core.

    .venv/bin/python perf/bench_inference.py [--model PATH] [--calls 2000] [--goals 12]
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from rlslm_ros.core.cost_to_go import ComfortChoice
from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.policy import StepPolicy
from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path
from rlslm_ros.core.world import GeodesicField, Obstacle, StaticMap

MAP_SIDE_M = 20.0  # 400 cells of 5 cm
RESOLUTION_M = 0.05
PERSONS = 10
TARGET_DECISION_P50_MS = 1.0
TARGET_GEODESIC_P50_MS = 50.0


def office_map() -> StaticMap:
    """A 20 m x 20 m room (400 x 400 cells plus walls) with 16 desks."""
    desks = [Obstacle("rectangle", center=(x, y), size=(1.6, 0.8)) for x in (3.0, 7.5, 12.0, 16.5)
             for y in (3.5, 8.0, 12.5, 17.0)]
    return StaticMap.from_obstacles(desks, base=StaticMap.room(MAP_SIDE_M, MAP_SIDE_M, RESOLUTION_M))


def percentiles_ms(fn: Callable[[int], object], n: int) -> tuple[float, float]:
    """p50 and p99 (ms) of ``fn(i)`` over n calls, after a few warm-up calls."""
    for i in range(5):
        fn(i)
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e3), float(np.percentile(times, 99) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=None, help="generalist zip (default: the bundled model)")
    parser.add_argument("--calls", type=int, default=2000, help="decisions to time")
    parser.add_argument("--goals", type=int, default=12, help="geodesic fields to time")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    import torch

    torch.set_num_threads(1)
    policy = GeneralistPolicy.load(args.model or resource_path(DEFAULT_MODEL))
    world = office_map()
    world.kernel_tables()
    world.obstacle_polygons()
    rng = np.random.default_rng(0)
    robot, goal = np.array([1.5, 1.5]), np.array([18.5, 18.5])
    free = []
    while len(free) < PERSONS:
        p = rng.uniform(1.0, MAP_SIDE_M - 1.0, 2)
        if world.clearance_m(p) > 0.5 and np.linalg.norm(p - robot) > 1.5:
            free.append(p)
    persons = np.zeros((PERSONS, 5))
    persons[:, :2] = free
    persons[:, 2] = rng.uniform(-np.pi, np.pi, PERSONS)
    persons[:, 3:5] = rng.uniform(-1.0, 1.0, (PERSONS, 2))
    jitter = rng.normal(0.0, 0.02, (args.calls + 5, PERSONS, 2))
    stepper = StepPolicy(policy, world)
    print(f"map {world.width_cells} x {world.height_cells} cells, {PERSONS} walking persons, model {policy.source}")

    def decide(i: int) -> object:
        moved = persons.copy()
        moved[:, :2] += jitter[i % len(jitter)]
        return stepper.next_step(robot, 0.0, goal, moved, 2.0)

    decision = percentiles_ms(decide, args.calls)
    standing = persons.copy()
    standing[:, 3:5] = 0.0
    still = StepPolicy(copy.copy(policy), world)

    def decide_standing(i: int) -> object:
        moved = standing.copy()
        moved[:, :2] += jitter[i % len(jitter)]
        return still.next_step(robot, 0.0, goal, moved, 2.0)

    decision_standing = percentiles_ms(decide_standing, args.calls)
    env, _, obs = stepper.model_env(robot, goal, persons, 2.0)
    layout = policy.observation
    # the same model with the one-step shield only (no walker lookahead, no standing-person rules)
    one_step = copy.copy(policy)
    one_step.walkers, one_step.standing = None, None

    def torch_probs(o: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.model.policy.get_distribution(torch.as_tensor(o[None])).distribution.probs.numpy()

    parts = {
        "observation": lambda i: layout.build(robot, goal, persons, 2.0, world, env.geodesic),
        "map ray cast": lambda i: world.ray_free_m(robot, np.linspace(0, 2 * np.pi, 20, endpoint=False), 0.3, 3.6),
        "torch actor": lambda i: torch_probs(obs),
        "actor (numpy copy)": lambda i: policy.action_probs(obs),
        "actor + shield": lambda i: policy.act(obs),
        "actor + one-step shield": lambda i: one_step.act(obs),
    }
    timed = {name: percentiles_ms(fn, max(200, args.calls // 4)) for name, fn in parts.items()}
    actor_p50 = timed["torch actor"][0]
    print(f"decision (StepPolicy.next_step): p50 {decision[0]:.3f} ms, p99 {decision[1]:.3f} ms "
          f"(target p50 <= {TARGET_DECISION_P50_MS:g} ms on a quiet core); "
          f"{decision[0] / actor_p50:.1f}x the torch actor")
    for name, (p50, p99) in timed.items():
        print(f"  {name:>23}: p50 {p50:.3f} ms, p99 {p99:.3f} ms")
    print(f"decision among {PERSONS} standing persons (with the comfort choice): p50 {decision_standing[0]:.3f} ms, "
          f"p99 {decision_standing[1]:.3f} ms; {decision_standing[0] / actor_p50:.1f}x the torch actor")

    goals = []
    while len(goals) < args.goals:
        g = rng.uniform(0.5, MAP_SIDE_M - 0.5, 2)
        if world.clearance_m(g) > 0.4:
            goals.append(g)
    GeodesicField(world, goals[0], 0.3)  # imports scikit-fmm
    field = percentiles_ms(lambda i: GeodesicField(world, goals[i % len(goals)], 0.3), args.goals)
    reference = percentiles_ms(lambda i: ndimage.distance_transform_edt(~world.blocked), args.goals)
    print(f"geodesic field, new goal: p50 {field[0]:.1f} ms, p99 {field[1]:.1f} ms "
          f"(target p50 <= {TARGET_GEODESIC_P50_MS:g} ms on a quiet core); "
          f"{field[0] / reference[0]:.1f}x scipy's distance transform of the grid ({reference[0]:.1f} ms)")
    choice = ComfortChoice()
    togo = percentiles_ms(lambda i: choice.cost_to_go(world, robot, goals[i % len(goals)], standing[:, :3], 2.0),
                          args.goals)
    print(f"comfort cost-to-go, new goal, {PERSONS} standing persons: p50 {togo[0]:.1f} ms, p99 {togo[1]:.1f} ms; "
          f"{togo[0] / reference[0]:.1f}x scipy's distance transform")


if __name__ == "__main__":
    main()
