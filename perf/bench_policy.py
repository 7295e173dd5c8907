"""Benchmark: the bundled generalist against the SLM-optimal oracle, on held-out scenes.

The model runs deterministically with its shield in its own environment mode; the oracle plans
the same scenes with the same moves (for the current model: full and half steps and the stay).
The reference is the oracle of the same run: ``cost_ratio`` is the ratio of the mean costs over
the scenes both completed. Suites (all from held-out seeds, which training and checkpoint
selection never draw):

- ``held_out``: random free-space scenes (``EVAL_SEEDS``), at sigma 0.5, 1 and 2 (``--sigmas``);
- ``single``, ``multi``, ``hrsc``: the generated paper-style suites (passes in front on HRSC);
- ``crowd_10_12``: free-space scenes with 10 to 12 persons, at sigma 1;
- ``buildings``: the building kinds of :mod:`rlslm_ros.core.buildings` (rooms with endpoints near
  the walls, corridors, doorways, offices, lobbies, free space), at sigma 0.5, 2 and 8;
- ``near_walls``: the paper's room with the start, the goal or both 0.3-0.8 m from a wall, at
  every sigma of 0, 0.5, 1, 2, 4, 8, 16, 24;
- ``walking``: building scenes whose persons walk (ORCA, constant velocity, social force), at 0.5 and 2.

It reports success, map and person collisions, the share of episodes that keep 0.45 m from
everyone, cost and discomfort as ratios of the oracle's, and passes in front. It then checks
invariance: on ``--invariance-scenes`` building scenes, the same scene translated by
(-1000, +250) m, and rotated by 90, 180 and 270 degrees (symmetries of the lattice and the grid),
must give the same path, moved. Timing is perf/bench_inference.py's.

    .venv/bin/python perf/bench_policy.py [--model models/rlslm_generalist.zip] [--scenes 500]
        [--buildings 240] [--sigmas 0.5,1,2] [--suites buildings,hrsc,...] [--out runs/bench_policy.json]
        [--update-manifest]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rlslm_ros.core.buildings import BUILDING_KINDS, BuildingConfig, building_suite
from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.generators import hrsc_suite, multi_suite, single_suite
from rlslm_ros.core.model_files import manifest_path
from rlslm_ros.core.random_scenes import EVAL_SEEDS, SceneConfig, random_scene
from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path
from rlslm_ros.planning.scoring import oracle_plans, run_scene, score_policy

SIGMAS = (0.5, 1.0, 2.0)
BUILDING_SIGMAS = (0.5, 2.0, 8.0)
NEAR_WALL_SIGMAS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 24.0)
WALKING_SIGMAS = (0.5, 2.0)
# Suites are numbered apart within the held-out range.
CROWD_SEED_OFFSET = 20_000_000
NEAR_WALL_SEED_OFFSET = 21_000_000
WALKING_SEED_OFFSET = 22_000_000
INVARIANCE_MOVES = ((-1000.0, 250.0, 0), (0.0, 0.0, 1), (0.0, 0.0, 2), (-1000.0, 250.0, 3))
INVARIANCE_TOLERANCE_M = 1e-6


def _turn(path: np.ndarray, dx: float, dy: float, quarter_turns: int) -> np.ndarray:
    out = np.array(path, dtype=np.float64)
    for _ in range(quarter_turns % 4):
        out = np.stack([-out[:, 1], out[:, 0]], axis=1)
    return out + [dx, dy]


def invariance(policy: GeneralistPolicy, scenes: list, sigma: float) -> dict[str, float]:
    """Per move: the share of scenes whose moved path is the moved original (same steps, within 1e-6 m)."""
    out: dict[str, float] = {}
    originals = [run_scene(policy, sc, sigma)[0].path for sc in scenes]
    for dx, dy, turns in INVARIANCE_MOVES:
        same = 0
        for sc, path in zip(scenes, originals, strict=True):
            moved = run_scene(policy, sc.transformed(dx, dy, turns), sigma)[0].path
            expected = _turn(path, dx, dy, turns)
            same += moved.shape == expected.shape and float(np.max(np.abs(moved - expected))) <= INVARIANCE_TOLERANCE_M
        out[f"translate({dx:g},{dy:g}) rotate {90 * turns} deg"] = same / max(len(scenes), 1)
    return out


def _display_path(path: Path) -> str:
    """``path`` relative to the working directory where it lies under it (manifests stay portable)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=None)
    parser.add_argument("--scenes", type=int, default=500, help="held-out random scenes (default 500)")
    parser.add_argument("--crowd-scenes", type=int, default=100, help="held-out scenes with 10-12 persons")
    parser.add_argument("--buildings", type=int, default=240, help="held-out building scenes (default 240)")
    parser.add_argument("--near-wall-scenes", type=int, default=50, help="rooms with endpoints near walls")
    parser.add_argument("--walking-scenes", type=int, default=120, help="building scenes with walking persons")
    parser.add_argument("--invariance-scenes", type=int, default=30, help="building scenes moved and turned")
    parser.add_argument("--sigmas", default=",".join(f"{s:g}" for s in SIGMAS),
                        help="comma-separated sigmas of the free-space suites (default 0.5,1,2)")
    parser.add_argument("--workers", type=int, default=2, help="processes for oracle planning")
    parser.add_argument("--out", type=Path, default=Path("runs/bench_policy.json"))
    parser.add_argument("--update-manifest", action="store_true", help="write the figures into the model's manifest")
    parser.add_argument("--suites", default="", help="comma-separated suites to run (default: all, and invariance)")
    args = parser.parse_args()
    bench_sigmas = tuple(float(v) for v in args.sigmas.split(",") if v.strip())
    near = dataclasses.replace(BuildingConfig(), near_wall_share=1.0)
    walking = dataclasses.replace(BuildingConfig(), moving_share=1.0)
    # Each suite's scenes are built only when it runs (the building suites take seconds to draw).
    suites: dict[str, tuple[Callable[[], list], tuple[float, ...]]] = {
        "held_out": (lambda: [random_scene(EVAL_SEEDS.start + i) for i in range(args.scenes)], bench_sigmas),
        "single": (single_suite, bench_sigmas),
        "multi": (multi_suite, bench_sigmas),
        "hrsc": (hrsc_suite, bench_sigmas),
        "crowd_10_12": (lambda: [random_scene(EVAL_SEEDS.start + CROWD_SEED_OFFSET + i,
                                              SceneConfig(min_persons=10, max_persons=12))
                                 for i in range(args.crowd_scenes)], (1.0,)),
        "buildings": (lambda: building_suite(args.buildings, kinds=BUILDING_KINDS), BUILDING_SIGMAS),
        "near_walls": (lambda: building_suite(args.near_wall_scenes, EVAL_SEEDS.start + NEAR_WALL_SEED_OFFSET,
                                              kinds=("room_near_walls",), cfg=near), NEAR_WALL_SIGMAS),
        "walking": (lambda: building_suite(args.walking_scenes, EVAL_SEEDS.start + WALKING_SEED_OFFSET,
                                           cfg=walking), WALKING_SIGMAS),
    }
    chosen = [v.strip() for v in args.suites.split(",") if v.strip()]
    unknown = sorted(set(chosen) - set(suites) - {"invariance"})
    if unknown:
        parser.error(f"unknown suites {unknown}; expected some of {sorted(suites) + ['invariance']}")
    if chosen and args.update_manifest:
        parser.error("--update-manifest records the whole benchmark; it cannot take --suites")
    if chosen:
        suites = {name: suite for name, suite in suites.items() if name in chosen}
    model_path = args.model or resource_path(DEFAULT_MODEL)
    policy = GeneralistPolicy.load(model_path)
    results: dict[str, dict] = {}
    started = time.time()
    for name, (build, sigmas) in suites.items():
        scenes = build()
        oracle = oracle_plans(scenes, sigmas, workers=args.workers, obs_mode=policy.obs_mode)
        scores = score_policy(policy, scenes, sigmas, oracle, obs_mode=policy.obs_mode)
        results[name] = {}
        for s, sc in scores.items():
            summ = sc.summary()
            summ["map_collisions"] = sum(r.reason == "collision_map" for r in sc.rows)
            summ["person_collisions"] = sum(r.reason == "collision_person" for r in sc.rows)
            results[name][f"{s:g}"] = summ
            print(f"{name:>12} sigma {s:>4g}: n={summ['episodes']:>3} success {summ['success_rate']:6.1%}  "
                  f"map/person collisions {summ['map_collisions']}/{summ['person_collisions']}  "
                  f"clear of 0.45 m {summ['no_intimate_rate']:6.1%}  cost x{summ['cost_ratio']:.3f}  "
                  f"discomfort x{summ['discomfort_ratio']:.3f}  pass in front {summ['pass_in_front']}", flush=True)
    moved = {} if chosen and "invariance" not in chosen else invariance(
        policy, building_suite(args.invariance_scenes, kinds=BUILDING_KINDS), 2.0)
    for move, share in moved.items():
        print(f"  invariance, {move}: {share:.0%} of {args.invariance_scenes} paths the same, moved", flush=True)
    report = {"model": _display_path(model_path), "suites": results, "invariance": moved,
              "wall_time_s": round(time.time() - started, 1)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1), encoding="utf-8")
    print(f"-> {args.out} ({report['wall_time_s']:.0f} s)")
    if args.update_manifest:
        mpath = manifest_path(model_path)
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
        command = "python perf/bench_policy.py --update-manifest" + (
            f" --sigmas {args.sigmas}" if bench_sigmas != SIGMAS else "")
        manifest["benchmark"] = {"command": command, **report}
        mpath.write_text(json.dumps(manifest, indent=1), encoding="utf-8")
        print(f"updated {mpath}")


if __name__ == "__main__":
    main()
