"""The generalist's training scene distribution: free space, buildings and walking crowds.

Every scene is a pure function of an integer seed and a :class:`SceneMix` (:func:`mix_scene`),
so a training or labelling job can name its scene by the seed alone and rebuild it anywhere (a
process-pool worker, a Ray node). Three families:

``building``
    :func:`rlslm_ros.core.buildings.building_scene`: the paper's room with endpoints near the
    walls, corridors, two rooms joined by a doorway, offices, lobbies, and free space (the
    random scenes, with HRSC-like ones), in the proportions of ``building.kind_weights``.
``walking``
    The same scenes with their persons walking to goals of their own (a share ``moving_share``
    of the non-crossing scenes): ORCA, constant velocity or social force
    (``walking_model_weights``); ORCA crowds see the robot in a share ``robot_visible_share``.
``crossing``
    CrowdNav-style circle and square crossings (:mod:`rlslm_ros.core.crowdnav`) with 1 to 12
    humans under ORCA, drawn from CrowdNav's training-phase seeds and beyond (``crossing_share``).

The family and its knobs are drawn from streams of the seed that no scene generator uses, so a
scene's walls, endpoints and persons depend only on the seed and its family's config.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from rlslm_ros.core.buildings import BuildingConfig, building_scene
from rlslm_ros.core.crowdnav import crowdnav_circle, crowdnav_crowd, crowdnav_square
from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.people.motion import MOTION_MODELS
from rlslm_ros.core.random_scenes import SceneConfig
from rlslm_ros.core.scenario import Scenario

__all__ = ["SceneMix", "mix_scene", "mix_family", "FAMILIES"]

FAMILIES = ("building", "walking", "crossing")
# Streams of the seed for the mix's own draws (the building generators use 100-106).
FAMILY_STREAM = 200
CROSSING_STREAM = 201
WALKING_STREAM = 202
# crowdnav.py's case seeds are seed * 1000 + i below 2**32: crossing scenes wrap their seed here.
CROSSING_SEED_SPAN = 4_000_000
# CrowdNav's training phase seeds its cases 2000 + i.
CROSSING_FIRST_SEED = 2


def _default_building() -> BuildingConfig:
    # The six kinds evenly; 0-12 persons everywhere; free space keeps the random scenes' HRSC-like share.
    return BuildingConfig(max_persons=12, free=SceneConfig(max_persons=12, hrsc_like_share=0.15))


@dataclass(frozen=True)
class SceneMix:
    """The training distribution's knobs.

    :param building: the building scenes (kinds, persons, sizes; its ``moving_share`` is ignored:
        this mix decides who walks)
    :param moving_share: share of the building-family draws whose persons walk
    :param walking_models: the crowd models of walking scenes, from ``MOTION_MODELS``
    :param walking_model_weights: their relative odds
    :param robot_visible_share: share of walking ORCA crowds (and crossings) that see the robot
    :param crossing_share: share of CrowdNav-style crossings among all scenes
    :param crossing_humans: range of the number of humans in a crossing (inclusive)
    :param crossing_radius_m: range of the circle's radius (m)
    :param square_share: share of square crossings among the crossings
    """

    building: BuildingConfig = field(default_factory=_default_building)
    moving_share: float = 0.35
    walking_models: tuple[str, ...] = ("orca", "constant_velocity", "social_force")
    walking_model_weights: tuple[float, ...] = (0.6, 0.25, 0.15)
    robot_visible_share: float = 0.3
    crossing_share: float = 0.15
    crossing_humans: tuple[int, int] = (1, 12)
    crossing_radius_m: tuple[float, float] = (4.0, 5.5)
    square_share: float = 0.3

    def __post_init__(self) -> None:
        for name in ("moving_share", "robot_visible_share", "crossing_share", "square_share"):
            value = getattr(self, name)
            if not 0.0 <= float(value) <= 1.0:
                raise ValueError(f"SceneMix.{name} must lie in [0, 1], got {value!r}")
        unknown = [m for m in self.walking_models if m not in MOTION_MODELS or m == "static"]
        if unknown or len(self.walking_models) != len(self.walking_model_weights) or not self.walking_models:
            raise ValueError(f"SceneMix.walking_models must be moving models of {MOTION_MODELS} with one weight "
                             f"each, got {self.walking_models!r} / {self.walking_model_weights!r}")
        lo, hi = self.crossing_humans
        if not 0 <= lo <= hi:
            raise ValueError(f"SceneMix.crossing_humans must be (low, high) with 0 <= low <= high, got {lo, hi}")


def mix_family(seed: int, mix: SceneMix) -> str:
    """The family of ``seed``'s scene: one of :data:`FAMILIES`."""
    rng = np.random.default_rng([int(seed), FAMILY_STREAM])
    if rng.random() < mix.crossing_share:
        return "crossing"
    return "walking" if rng.random() < mix.moving_share else "building"


@lru_cache(maxsize=64)
def mix_scene(seed: int, mix: SceneMix = SceneMix(), task: TaskParams = TaskParams()) -> Scenario:
    """The training scene named by ``seed`` (module docstring); cached, as labelling jobs ask for the
    same scene many times.

    :param seed: a non-negative integer (training draws from ``TRAIN_SEEDS``)
    """
    family = mix_family(seed, mix)
    if family == "crossing":
        return _crossing(seed, mix, task)
    cfg = dataclasses.replace(mix.building, moving_share=0.0)
    if family == "walking":
        rng = np.random.default_rng([int(seed), WALKING_STREAM])
        weights = np.asarray(mix.walking_model_weights, dtype=float)
        model = mix.walking_models[int(rng.choice(len(weights), p=weights / weights.sum()))]
        visible = model == "orca" and bool(rng.random() < mix.robot_visible_share)
        cfg = dataclasses.replace(mix.building, moving_share=1.0, moving_model=model)
        scene = building_scene(seed, cfg=cfg, task=task)
        if visible and scene.crowd.model == "orca":
            scene = dataclasses.replace(scene, crowd=dataclasses.replace(scene.crowd, robot_visible=True),
                                        static_map=scene.static_map)
        return scene
    return building_scene(seed, cfg=cfg, task=task)


def _crossing(seed: int, mix: SceneMix, task: TaskParams) -> Scenario:
    rng = np.random.default_rng([int(seed), CROSSING_STREAM])
    humans = int(rng.integers(mix.crossing_humans[0], mix.crossing_humans[1] + 1))
    radius = float(rng.uniform(*mix.crossing_radius_m))
    case_seed = CROSSING_FIRST_SEED + int(seed) % CROSSING_SEED_SPAN
    if rng.random() < mix.square_share:
        scene = crowdnav_square(1, seed=case_seed, humans=humans, robot_circle_radius_m=radius, task=task)[0]
    else:
        scene = crowdnav_circle(1, seed=case_seed, humans=humans, radius_m=radius, task=task)[0]
    crowd = crowdnav_crowd()
    if rng.random() < mix.robot_visible_share:
        crowd = dataclasses.replace(crowd, robot_visible=True)
    kind = "square" if "square" in scene.name else "circle"
    return dataclasses.replace(scene, name=f"crossing_{kind}_{seed}", crowd=crowd)
