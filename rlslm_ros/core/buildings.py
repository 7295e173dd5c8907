"""Building scenes for training and evaluation: rooms, corridors, doorways, offices and lobbies.

Each scene is a pure function of an integer seed and a :class:`BuildingConfig`
(:func:`building_scene`), like the free-space scenes of :mod:`rlslm_ros.core.random_scenes`, and
uses the same seed ranges: ``TRAIN_SEEDS`` for training, ``VALIDATION_SEEDS`` and ``EVAL_SEEDS``
held out. Each kind (:data:`BUILDING_KINDS`) has its own generator ``<kind>_scene(rng, name,
cfg)`` and draws from its own stream ``np.random.default_rng([seed, KIND_STREAM[kind]])``, so
kinds with the same seed differ; without a kind, :func:`building_scene` draws one from the seed
(a stream of its own) with ``cfg.kind_weights``.

``room_near_walls``
    The paper's 15 m room, start, goal and persons anywhere in it; in a share of the scenes the
    start, the goal or both stand only 0.3-0.8 m from a wall (0.3 m is the robot's radius).
``corridor``
    A straight corridor 1.6-3.0 m wide and 12-25 m long with closed ends (or, in a share, an
    L-shaped one), start and goal near its two ends, people standing along its walls: singles
    facing across or along it, pairs and groups of 3 in conversation.
``doorway``
    Two rooms side by side joined by one door 0.9-1.2 m wide in their shared wall, start in one
    and goal in the other (in most scenes placed so that the wall is in the way: the way through
    the door is at least 1.5 m longer than the straight line), a person standing 0.5-2 m from
    the door, a few others.
``office``
    A room with desks and chairs in rows or islands (aisles of at least 1 m between them and to
    the walls), people sitting or standing at desks facing them, start and goal in the aisles or
    at the door (a point just inside a wall).
``lobby``
    A large room with round or square pillars, people in groups, start and goal across it.
``free``
    The free-space scene :func:`random_scene` of the same seed, unchanged (renamed).

Every scene passes :meth:`Scenario.validate`, and its people leave the robot a way through: with
every person a disc of ``person_radius_m`` drawn onto the map, a path for the robot's disc still
joins start and goal (the geodesic distance is finite); a draw that fails either is drawn again
with the same generator, at most ``cfg.max_attempts`` times, then RuntimeError. The buildings
are made of :class:`Obstacle` shapes inside a :class:`Room` (rasterised at ``cfg.resolution_m``,
5 cm), so a scene's YAML (``scenario.to_dict()``) rebuilds the same map cell for cell. With
``cfg.offset_m`` set the whole building moves there in the world frame; the room's four walls
then become rectangle obstacles (a :class:`Room` is always at the origin).

People. ``cfg.crowd`` (default: standing still) is the scene's :class:`CrowdParams`. In a share
``cfg.moving_share`` of the scenes the persons walk: each gets a goal elsewhere in the free space
that it sees in a straight line, at least ``moving_goal_min_m`` away, an initial velocity toward
it at the scene's preferred speed (drawn from ``moving_speed_mps``), and the crowd model
``moving_model`` (ORCA); a person that finds no such goal stands. The walking draw comes after
the building's, so ``moving_share`` never changes a scene's walls, start, goal or person
positions. Scenario YAML holds only some :class:`CrowdParams` fields (model, speed, radius, time
step, robot visibility): a ``cfg.crowd`` that sets others does not survive a round trip.

``free`` scenes are :func:`random_scene`'s as they are: validated, but their persons are not checked for
leaving a way (random_scene never did), and they are not moved unless ``cfg.offset_m`` is set.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np

from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.people.motion import MOTION_MODELS, CrowdParams
from rlslm_ros.core.random_scenes import EVAL_SEEDS, TRAIN_SEEDS, VALIDATION_SEEDS, SceneConfig, random_scene
from rlslm_ros.core.scenario import Person, Room, Scenario, ScenarioError
from rlslm_ros.core.world import ROOM_WALL_M, MapError, Obstacle, StaticMap

__all__ = [
    "BUILDING_KINDS",
    "KIND_STREAM",
    "PAPER_ROOM",
    "BuildingConfig",
    "room_near_walls_scene",
    "corridor_scene",
    "doorway_scene",
    "office_scene",
    "lobby_scene",
    "free_scene",
    "SCENE_GENERATORS",
    "building_kind",
    "building_scene",
    "building_suite",
    "BuildingSampler",
    "passable",
    "TRAIN_SEEDS",
    "VALIDATION_SEEDS",
    "EVAL_SEEDS",
]

BUILDING_KINDS = ("room_near_walls", "corridor", "doorway", "office", "lobby", "free")
# Random stream of each kind: np.random.default_rng([seed, KIND_STREAM[kind]]).
KIND_STREAM = {"room_near_walls": 101, "corridor": 102, "doorway": 103, "office": 104, "lobby": 105, "free": 106}
# Stream of the kind draw of building_scene(seed) without a kind.
KIND_CHOICE_STREAM = 100
# The paper's room (m).
PAPER_ROOM = Room(15.0, 15.0)

# Bounded loops: group draws per placement of persons, redraws of the persons of one building
# before the building is drawn again, draws of a start-goal pair, of one office unit's place, of
# one pillar's place, and candidate goals of one walking person.
GROUP_ATTEMPTS = 200
PERSON_REDRAWS = 4
POINT_ATTEMPTS = 500
UNIT_ATTEMPTS = 80
PILLAR_ATTEMPTS = 200
WALKING_GOAL_CANDIDATES = 64
# The analytic clearances below are measured to the true shapes; the map's blocked cells reach up
# to half a cell diagonal beyond them, so checks against the map add this many cells (of
# cfg.resolution_m) of slack.
RASTER_SLACK_CELLS = 0.75
# A group along a corridor wall must leave the robot's disc this much more than its diameter (m).
CORRIDOR_PASS_SLACK_M = 0.1
# Members of a corridor group in conversation: a group of this many.
CORRIDOR_GROUP_SIZE = 3
# Circles of the rooms and lobbies: 3 or 4 persons.
CIRCLE_SIZES = (3, 4)
# Where along the start-goal line (fraction of it) a near-line group stands.
LINE_ALONG = (0.2, 0.8)
# A person near the door stands within this angle of the door's axis (rad, either side).
DOOR_PERSON_MAX_ANGLE_RAD = math.radians(70.0)
# Points across the door at which the way's length through it is bounded from below.
DOOR_CROSSING_SAMPLES = 25
# Desks of an island: one pair back to back, or two pairs side by side.
ISLAND_DESKS = (2, 4)
# Even odds: which end is the start, which side of a corridor or door a person takes, which
# way a single faces along a corridor.
FAIR_COIN = 0.5


@dataclass(frozen=True)
class BuildingConfig:
    """Knobs of the building scene distribution.

    General

    :param kind_weights: relative odds of each kind of :data:`BUILDING_KINDS` (in that order)
        when :func:`building_scene` is given no kind
    :param max_persons: most persons in a scene of any kind (caps every count below)
    :param offset_m: (x, y) (m): where the building's corner (0, 0) lies in the world frame
    :param resolution_m: cell side of the scenes' maps (m)
    :param max_attempts: draws of a scene before :class:`RuntimeError`
    :param random_orientation: turn corridors and doorways by a random multiple of 90 degrees
    :param crowd: the scenes' crowd model; None: the persons stand still (``CrowdParams()``)
    :param moving_share: probability that a scene's persons walk (module docstring)
    :param moving_model: the crowd model of walking scenes, one of ``MOTION_MODELS``
    :param moving_speed_mps: range of a walking scene's preferred speed (m/s)
    :param moving_goal_min_m: a walking person's goal lies at least this far from it (m)
    :param endpoint_clearance_m: persons keep this far from start and goal (m)
    :param endpoint_wall_gap_m: start and goal keep this far from walls and furniture (m), except
        the near-wall endpoints of ``room_near_walls`` and the door point of ``office``
    :param person_wall_gap_m: a person's centre keeps this far from walls and furniture (m): with
        the default, its body disc (0.3 m) touches none
    :param person_spacing_m: persons of different groups keep this far apart (m)
    :param pair_gap_m: range of the distance between two persons in conversation (m)
    :param circle_radius_m: range of the radius of a circle of 3-4 persons facing its centre (m)
    :param group_weights: relative odds of a single, a pair and a circle (rooms)
    :param facing_jitter_rad: noise (rad, +-) on a facing that the layout sets (along or across
        a corridor, toward a desk, toward the partner)
    :param on_line_share: probability that a group stands near the start-goal line (rooms, lobbies)
    :param line_offset_m: standard deviation of a near-line group's offset from the line (m)
    :param min_start_goal_m: smallest start-goal distance (m) of rooms, doorways and offices

    room_near_walls

    :param near_wall_share: probability that the start, the goal or both stand near a wall
    :param near_wall_margin_m: range of a near-wall endpoint's distance to its wall beyond the
        robot's radius (m): with the defaults 0.3-0.8 m from the wall
    :param room_wall_margin_m: other endpoints keep this far from the walls (m)
    :param room_persons: range of the number of persons

    corridor

    :param corridor_width_m: range of the width (m)
    :param corridor_length_m: range of the length (m), along the centre line of an L
    :param l_shape_share: probability of an L-shaped corridor (two legs of the same width)
    :param corridor_min_leg_m: each leg of an L is at least this long (m), along the centre line
    :param corridor_end_gap_m: range of the start's and goal's distance to the end walls (m)
    :param corridor_persons: range of the number of persons
    :param corridor_wall_gap_m: range of how much farther than ``person_wall_gap_m`` a person
        stands from its wall (m)
    :param corridor_group_radius_m: range of the radius of a group of 3 in conversation (m)
    :param corridor_group_weights: relative odds of a single, a pair and a group of 3
    :param facing_across_share: probability that a single person faces across the corridor
        (else along it)

    doorway

    :param doorway_room_m: range of each room's width and depth (m)
    :param door_width_m: range of the door's clear width (m)
    :param door_wall_m: thickness of the shared wall (m)
    :param door_corner_margin_m: the door keeps this far from the rooms' corners (m)
    :param door_person_distance_m: range of the door person's distance from the door's centre (m)
    :param doorway_extra_persons: range of the number of other persons
    :param door_detour_share: probability that the wall stands in the way: the way through the
        door is then at least ``door_detour_m`` longer than the straight line
    :param door_detour_m: that least detour (m)

    office

    :param office_room_m: range of the room's width and depth (m)
    :param office_desks: range of the number of desks
    :param desk_length_m: range of a desk's length (m)
    :param desk_depth_m: range of a desk's depth (m)
    :param chair_size_m: range of a chair's side or diameter (m)
    :param round_chair_share: probability that an office's chairs are round (else square)
    :param chair_gap_m: range of the gap between a desk and its chair (m)
    :param aisle_m: least width of the aisles between rows or islands, and to the walls (m)
    :param office_row_share: probability that an office has rows of desks (else islands)
    :param office_row_desks: range of the number of desks side by side in a row
    :param office_yaw_jitter_rad: a row or island is turned by a multiple of 90 degrees plus up
        to this (rad, +-)
    :param office_persons: range of the number of persons at desks
    :param standing_share: probability that a person at a desk stands (else sits)
    :param standing_extra_m: range of how much farther from the desk than its chair a standing
        person is (m)
    :param office_door_share: probability that the start or the goal is at the door
    :param office_door_inset_m: the door point is this far inside its wall (m)

    lobby

    :param lobby_room_m: range of the room's width and depth (m)
    :param lobby_pillars: range of the number of pillars
    :param pillar_size_m: range of a pillar's radius or half side (m)
    :param round_pillar_share: probability that a pillar is round (else square)
    :param pillar_gap_m: pillars keep this far from each other and from the walls (m)
    :param lobby_persons: range of the number of persons
    :param lobby_group_weights: relative odds of a single, a pair and a circle
    :param lobby_endpoint_band_m: start and goal stand within this of opposite walls (m)

    free

    :param free: the free-space scenes' config (its ``max_persons`` capped by ``max_persons``)
    """

    kind_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    max_persons: int = 12
    offset_m: tuple[float, float] = (0.0, 0.0)
    resolution_m: float = 0.05
    max_attempts: int = 100
    random_orientation: bool = True
    crowd: CrowdParams | None = None
    moving_share: float = 0.0
    moving_model: str = "orca"
    moving_speed_mps: tuple[float, float] = (0.5, 1.3)
    moving_goal_min_m: float = 3.0
    endpoint_clearance_m: float = 1.0
    endpoint_wall_gap_m: float = 0.5
    person_wall_gap_m: float = 0.3
    person_spacing_m: float = 0.8
    pair_gap_m: tuple[float, float] = (1.0, 1.6)
    circle_radius_m: tuple[float, float] = (0.6, 1.0)
    group_weights: tuple[float, float, float] = (0.5, 0.3, 0.2)
    facing_jitter_rad: float = 0.35
    on_line_share: float = 0.5
    line_offset_m: float = 0.6
    min_start_goal_m: float = 5.0
    # room_near_walls
    near_wall_share: float = 0.5
    near_wall_margin_m: tuple[float, float] = (0.0, 0.5)
    room_wall_margin_m: float = 1.0
    room_persons: tuple[int, int] = (0, 8)
    # corridor
    corridor_width_m: tuple[float, float] = (1.6, 3.0)
    corridor_length_m: tuple[float, float] = (12.0, 25.0)
    l_shape_share: float = 0.3
    corridor_min_leg_m: float = 5.0
    corridor_end_gap_m: tuple[float, float] = (0.6, 1.5)
    corridor_persons: tuple[int, int] = (0, 6)
    corridor_wall_gap_m: tuple[float, float] = (0.0, 0.25)
    corridor_group_radius_m: tuple[float, float] = (0.45, 0.6)
    corridor_group_weights: tuple[float, float, float] = (0.5, 0.3, 0.2)
    facing_across_share: float = 0.5
    # doorway
    doorway_room_m: tuple[float, float] = (5.0, 9.0)
    door_width_m: tuple[float, float] = (0.9, 1.2)
    door_wall_m: float = 0.2
    door_corner_margin_m: float = 0.5
    door_person_distance_m: tuple[float, float] = (0.5, 2.0)
    doorway_extra_persons: tuple[int, int] = (0, 4)
    door_detour_share: float = 0.8
    door_detour_m: float = 1.5
    # office
    office_room_m: tuple[float, float] = (10.0, 16.0)
    office_desks: tuple[int, int] = (4, 10)
    desk_length_m: tuple[float, float] = (1.2, 1.6)
    desk_depth_m: tuple[float, float] = (0.6, 0.8)
    chair_size_m: tuple[float, float] = (0.45, 0.55)
    round_chair_share: float = 0.5
    chair_gap_m: tuple[float, float] = (0.15, 0.3)
    aisle_m: float = 1.0
    office_row_share: float = 0.5
    office_row_desks: tuple[int, int] = (2, 4)
    office_yaw_jitter_rad: float = 0.2
    office_persons: tuple[int, int] = (1, 6)
    standing_share: float = 0.3
    standing_extra_m: tuple[float, float] = (0.1, 0.3)
    office_door_share: float = 0.5
    office_door_inset_m: float = 0.6
    # lobby
    lobby_room_m: tuple[float, float] = (12.0, 20.0)
    lobby_pillars: tuple[int, int] = (3, 9)
    pillar_size_m: tuple[float, float] = (0.3, 0.6)
    round_pillar_share: float = 0.5
    pillar_gap_m: float = 1.5
    lobby_persons: tuple[int, int] = (2, 10)
    lobby_group_weights: tuple[float, float, float] = (0.2, 0.4, 0.4)
    lobby_endpoint_band_m: float = 2.0
    # free
    free: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        if len(self.kind_weights) != len(BUILDING_KINDS):
            raise ValueError(f"BuildingConfig.kind_weights needs {len(BUILDING_KINDS)} weights "
                             f"({', '.join(BUILDING_KINDS)}), got {len(self.kind_weights)}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("crowd", "free", "moving_model", "random_orientation"):
                continue
            numbers = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in numbers):
                raise ValueError(f"BuildingConfig.{f.name} must be finite numbers, got {value!r}")
            if f.name != "offset_m" and any(v < 0 for v in numbers):
                raise ValueError(f"BuildingConfig.{f.name} must be >= 0, got {value!r}")
            if f.name.endswith("_share") and value > 1:
                raise ValueError(f"BuildingConfig.{f.name} is a probability, got {value!r}")
            if (isinstance(value, tuple) and len(value) == 2 and f.name not in ("offset_m",)
                    and not f.name.endswith("weights") and value[0] > value[1]):
                raise ValueError(f"BuildingConfig.{f.name} is a range (low, high), got {value!r}")
        if sum(self.kind_weights) <= 0:
            raise ValueError("BuildingConfig.kind_weights must not all be zero")
        if self.moving_model not in MOTION_MODELS:
            raise ValueError(f"BuildingConfig.moving_model must be one of {MOTION_MODELS}, got {self.moving_model!r}")
        if self.resolution_m <= 0 or self.max_attempts < 1:
            raise ValueError("BuildingConfig.resolution_m must be > 0 and max_attempts >= 1")


DEFAULT_CONFIG = BuildingConfig()


class _Reject(Exception):
    """A draw that breaks a rule; the scene is drawn again."""


# --- geometry -------------------------------------------------------------------------------------

def _wrap(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def _snap(value_m: float, resolution_m: float) -> float:
    """``value_m`` rounded to whole cells, so that room sides and inner walls lie on cell edges."""
    return round(value_m / resolution_m) * resolution_m


def _coin(rng: np.random.Generator) -> bool:
    return bool(rng.random() < FAIR_COIN)


def _uniform(rng: np.random.Generator, bounds: Sequence[float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _count(rng: np.random.Generator, bounds: Sequence[int], cap: int) -> int:
    return min(int(rng.integers(int(bounds[0]), int(bounds[1]) + 1)), int(cap))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0 else min(max(float((p - a) @ ab) / denom, 0.0), 1.0)
    return float(np.hypot(*(p - (a + t * ab))))


def _polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance (m) from ``p`` to a polygon's boundary; negative when ``p`` is inside."""
    d = min(_segment_distance(p, poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly)))
    x, y = p
    inside = False
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return -d if inside else d


def _obstacle_distance(ob: Obstacle, p: np.ndarray) -> float:
    """Distance (m) from ``p`` to a shape; negative inside it."""
    if ob.kind == "circle":
        return float(np.hypot(*(p - np.asarray(ob.center)))) - ob.radius_m
    if ob.kind == "wall":
        pts = np.asarray(ob.points, dtype=np.float64)
        return min(_segment_distance(p, a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)) - ob.thickness_m / 2
    return _polygon_distance(p, ob.outline())


def _convex_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) between two convex polygons; 0 when they overlap (separating axes)."""
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            normal = np.array([-edge[1], edge[0]])
            pa, pb = a @ normal, b @ normal
            if pa.max() < pb.min() or pb.max() < pa.min():
                break
        else:
            continue
        break
    else:
        return 0.0
    gaps = [_segment_distance(v, q[i], q[(i + 1) % len(q)]) for p, q in ((a, b), (b, a)) for v in p
            for i in range(len(q))]
    return min(gaps)


def _rectangle(x0: float, y0: float, x1: float, y1: float) -> Obstacle:
    """An axis-aligned rectangle obstacle over [x0, x1] x [y0, y1] (m)."""
    return Obstacle("rectangle", center=((x0 + x1) / 2.0, (y0 + y1) / 2.0), size=(x1 - x0, y1 - y0))


def _enclosure_walls(width_m: float, height_m: float, wall_m: float = ROOM_WALL_M) -> list[Obstacle]:
    """The four walls of the room [0, w] x [0, h] as rectangles, as :meth:`StaticMap.room` has them."""
    return [_rectangle(-wall_m, -wall_m, 0.0, height_m + wall_m), _rectangle(width_m, -wall_m, width_m + wall_m,
                                                                             height_m + wall_m),
            _rectangle(0.0, -wall_m, width_m, 0.0), _rectangle(0.0, height_m, width_m, height_m + wall_m)]


@dataclass
class _Layout:
    """A building in its own frame: the room [0, w] x [0, h], shapes inside, start, goal, persons."""

    width_m: float
    height_m: float
    obstacles: list[Obstacle] = field(default_factory=list)
    start: tuple[float, float] = (0.0, 0.0)
    goal: tuple[float, float] = (0.0, 0.0)
    persons: list[Person] = field(default_factory=list)
    description: str = ""

    def clearance(self, xy: Sequence[float], obstacles: Sequence[Obstacle] | None = None) -> float:
        """Distance (m) from a point to the room's walls and the shapes (negative inside one)."""
        p = np.asarray(xy, dtype=np.float64)
        best = min(p[0], self.width_m - p[0], p[1], self.height_m - p[1])
        for ob in self.obstacles if obstacles is None else obstacles:
            best = min(best, _obstacle_distance(ob, p))
        return float(best)

    def turned(self, quarter_turns: int) -> _Layout:
        """The layout turned by ``quarter_turns`` x 90 degrees, back into [0, w'] x [0, h']."""
        k = int(quarter_turns) % 4
        if k == 0:
            return self
        w, h = (self.height_m, self.width_m) if k % 2 else (self.width_m, self.height_m)
        cx, cy = self.width_m / 2.0, self.height_m / 2.0

        def move(p: Sequence[float]) -> tuple[float, float]:
            x, y = float(p[0]) - cx, float(p[1]) - cy
            for _ in range(k):
                x, y = -y, x
            return (x + w / 2.0, y + h / 2.0)

        turn = k * math.pi / 2.0
        persons = [Person(*move((p.x, p.y)), _wrap(p.yaw + turn)) for p in self.persons]
        obstacles = [o.transformed(-cx, -cy).transformed(w / 2.0, h / 2.0, k) for o in self.obstacles]
        return _Layout(w, h, obstacles, move(self.start), move(self.goal), persons, self.description)

    def scenario(self, name: str, cfg: BuildingConfig, crowd: CrowdParams,
                 static_map: StaticMap | None = None) -> Scenario:
        """The scene in the world frame: the building moved to ``cfg.offset_m`` (``static_map``: its
        map, when already built)."""
        ox, oy = (float(v) for v in cfg.offset_m)
        persons = tuple(self.persons)
        start, goal = (float(self.start[0]), float(self.start[1])), (float(self.goal[0]), float(self.goal[1]))
        if ox == 0.0 and oy == 0.0:
            return Scenario(name=name, start=start, goal=goal, persons=persons,
                            room=Room(self.width_m, self.height_m), description=self.description,
                            obstacles=tuple(self.obstacles), obstacle_resolution_m=cfg.resolution_m,
                            static_map=static_map, crowd=crowd)
        walls = _enclosure_walls(self.width_m, self.height_m)
        moved = [Person(p.x + ox, p.y + oy, p.yaw, p.vx, p.vy,
                        None if p.goal is None else (p.goal[0] + ox, p.goal[1] + oy)) for p in persons]
        return Scenario(name=name, start=(start[0] + ox, start[1] + oy), goal=(goal[0] + ox, goal[1] + oy),
                        persons=tuple(moved), description=self.description,
                        obstacles=tuple(o.transformed(ox, oy) for o in walls + list(self.obstacles)),
                        obstacle_resolution_m=cfg.resolution_m, static_map=static_map, crowd=crowd)


def passable(scene: Scenario, task: TaskParams = TaskParams()) -> bool:
    """Whether the robot's disc gets from start to goal with every person a disc of
    ``task.person_radius_m`` drawn onto the map (a finite geodesic distance). True without a map."""
    if scene.static_map is None:
        return True
    world = scene.static_map
    if scene.persons:
        discs = [Obstacle("circle", center=(p.x, p.y), radius_m=task.person_radius_m) for p in scene.persons]
        world = StaticMap.from_obstacles(discs, base=world, source="persons")
    try:
        return bool(world.geodesic(scene.goal, task.robot_radius_m).reachable(np.asarray(scene.start)))
    except MapError:  # the goal is blocked
        return False


# --- persons --------------------------------------------------------------------------------------

def _slack(cfg: BuildingConfig) -> float:
    return RASTER_SLACK_CELLS * cfg.resolution_m


def _fits(layout: _Layout, p: Person, placed: Sequence[Person], cfg: BuildingConfig,
          obstacles: Sequence[Obstacle] | None = None) -> bool:
    """A person's centre keeps off walls and furniture, away from start, goal and the others."""
    xy = (p.x, p.y)
    if layout.clearance(xy, obstacles) < cfg.person_wall_gap_m + _slack(cfg):
        return False
    if min(math.dist(xy, layout.start), math.dist(xy, layout.goal)) < cfg.endpoint_clearance_m:
        return False
    return all(math.dist(xy, (q.x, q.y)) >= cfg.person_spacing_m for q in placed)


def _group(rng: np.random.Generator, kind: int, centre: np.ndarray, cfg: BuildingConfig,
           sizes: Sequence[int] = CIRCLE_SIZES) -> list[Person]:
    """Persons of one group around ``centre``: 0 single, 1 facing pair, 2 circle facing its centre."""
    if kind == 0:
        return [Person(float(centre[0]), float(centre[1]), float(rng.uniform(-math.pi, math.pi)))]
    if kind == 1:
        axis = float(rng.uniform(-math.pi, math.pi))
        half = _uniform(rng, cfg.pair_gap_m) / 2.0
        u = np.array([math.cos(axis), math.sin(axis)])
        a, b = centre - half * u, centre + half * u
        return [Person(float(a[0]), float(a[1]), _wrap(axis)), Person(float(b[0]), float(b[1]), _wrap(axis + math.pi))]
    count = int(rng.choice(np.asarray(sizes)))
    radius = _uniform(rng, cfg.circle_radius_m)
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    members = []
    for i in range(count):
        ang = phase + 2.0 * math.pi * i / count
        members.append(Person(float(centre[0] + radius * math.cos(ang)), float(centre[1] + radius * math.sin(ang)),
                              _wrap(ang + math.pi)))
    return members


def _weights(w: Sequence[float]) -> np.ndarray:
    arr = np.asarray(w, dtype=np.float64)
    return arr / arr.sum()


def _place_groups(rng: np.random.Generator, layout: _Layout, target: int, centre: Callable[[], np.ndarray],
                  weights: Sequence[float], cfg: BuildingConfig, placed: Sequence[Person] = ()) -> list[Person]:
    """Groups at ``centre()`` until ``target`` persons stand (or the draws run out)."""
    persons = list(placed)
    p = _weights(weights)
    for _ in range(GROUP_ATTEMPTS):
        if len(persons) >= target:
            break
        group = _group(rng, int(rng.choice(3, p=p)), centre(), cfg)
        if len(persons) + len(group) > target:
            continue
        if all(_fits(layout, m, persons, cfg) for m in group):
            persons.extend(group)
    return persons


def _line_or_anywhere(rng: np.random.Generator, layout: _Layout, cfg: BuildingConfig) -> Callable[[], np.ndarray]:
    """Group centres: near the start-goal line in a share ``on_line_share``, else anywhere in the room."""
    start, goal = np.asarray(layout.start), np.asarray(layout.goal)
    line = goal - start
    normal = np.array([-line[1], line[0]]) / max(float(np.hypot(*line)), 1e-9)

    def centre() -> np.ndarray:
        if rng.random() < cfg.on_line_share:
            return start + _uniform(rng, LINE_ALONG) * line + rng.normal(0.0, cfg.line_offset_m) * normal
        return rng.uniform((0.0, 0.0), (layout.width_m, layout.height_m))

    return centre


# --- the kinds ------------------------------------------------------------------------------------

_PersonsFn = Callable[[], tuple[list[Person], list[Obstacle]]]


def _draw_room_near_walls(rng: np.random.Generator, cfg: BuildingConfig,
                          task: TaskParams) -> tuple[_Layout, _PersonsFn]:
    w, h = PAPER_ROOM.width_m, PAPER_ROOM.height_m
    layout = _Layout(w, h)
    near = rng.random() < cfg.near_wall_share
    which = int(rng.integers(3))  # near a wall: 0 the start, 1 the goal, 2 both

    def interior() -> np.ndarray:
        m = cfg.room_wall_margin_m
        return rng.uniform((m, m), (w - m, h - m))

    def near_wall() -> np.ndarray:
        side = int(rng.integers(4))
        gap = task.robot_radius_m + _uniform(rng, cfg.near_wall_margin_m)
        along = _uniform(rng, (cfg.room_wall_margin_m, (w if side < 2 else h) - cfg.room_wall_margin_m))
        return np.array([(along, gap), (along, h - gap), (gap, along), (w - gap, along)][side])

    for _ in range(POINT_ATTEMPTS):
        start = near_wall() if near and which in (0, 2) else interior()
        goal = near_wall() if near and which in (1, 2) else interior()
        if math.dist(start, goal) >= cfg.min_start_goal_m:
            break
    else:
        raise _Reject("no start-goal pair far enough apart")
    layout.start, layout.goal = tuple(start), tuple(goal)
    label = ("start", "goal", "start and goal")[which] + " near a wall" if near else "start and goal inside"
    layout.description = f"15 m room, {label}"
    centre = _line_or_anywhere(rng, layout, cfg)

    def persons() -> tuple[list[Person], list[Obstacle]]:
        target = _count(rng, cfg.room_persons, cfg.max_persons)
        return _place_groups(rng, layout, target, centre, cfg.group_weights, cfg), layout.obstacles

    return layout, persons


def _draw_corridor(rng: np.random.Generator, cfg: BuildingConfig, task: TaskParams) -> tuple[_Layout, _PersonsFn]:
    res = cfg.resolution_m
    width = _snap(_uniform(rng, cfg.corridor_width_m), res)
    length = _uniform(rng, cfg.corridor_length_m)
    l_shaped = rng.random() < cfg.l_shape_share
    if not l_shaped:
        length = _snap(length, res)
        layout = _Layout(length, width)
        axis = [np.array([0.0, width / 2.0]), np.array([length, width / 2.0])]
        shape = f"straight corridor {width:.2f} m wide, {length:.2f} m long"
    else:
        # legs along the centre line: (A - w/2) along +x, then (B - w/2) along +y
        first = _uniform(rng, (cfg.corridor_min_leg_m, max(cfg.corridor_min_leg_m, length - cfg.corridor_min_leg_m)))
        a = _snap(first + width / 2.0, res)
        b = _snap(max(length - first, cfg.corridor_min_leg_m) + width / 2.0, res)
        layout = _Layout(a, b, [_rectangle(0.0, width, a - width, b)])
        axis = [np.array([0.0, width / 2.0]), np.array([a - width / 2.0, width / 2.0]), np.array([a - width / 2.0, b])]
        shape = (f"L-shaped corridor {width:.2f} m wide, legs {a:.2f} m and {b:.2f} m "
                 f"({a + b - width:.2f} m along its centre line)")
    seg_len = [float(np.hypot(*(q - p))) for p, q in zip(axis[:-1], axis[1:], strict=True)]
    total = sum(seg_len)

    def at(s: float) -> tuple[np.ndarray, np.ndarray]:
        """Point on the centre line at arc length ``s``, and the direction there."""
        for p, q, n in zip(axis[:-1], axis[1:], seg_len, strict=True):
            if s <= n or q is axis[-1]:
                u = (q - p) / n
                return p + min(s, n) * u, u
            s -= n
        raise AssertionError("unreachable")

    lateral = max(0.0, width / 2.0 - cfg.endpoint_wall_gap_m)
    ends = []
    for s in (_uniform(rng, cfg.corridor_end_gap_m), total - _uniform(rng, cfg.corridor_end_gap_m)):
        c, u = at(s)
        ends.append(c + float(rng.uniform(-lateral, lateral)) * np.array([-u[1], u[0]]))
    if _coin(rng):
        ends.reverse()
    layout.start, layout.goal = tuple(ends[0]), tuple(ends[1])
    layout.description = shape
    p_kind = _weights(cfg.corridor_group_weights)
    max_extent = width - 2.0 * task.robot_radius_m - CORRIDOR_PASS_SLACK_M
    jitter = cfg.facing_jitter_rad

    def group() -> list[Person]:
        kind = int(rng.choice(3, p=p_kind))
        c, u = at(float(rng.uniform(0.0, total)))
        n = np.array([-u[1], u[0]])
        side = 1.0 if _coin(rng) else -1.0
        wall_gap = cfg.person_wall_gap_m + _slack(cfg) + _uniform(rng, cfg.corridor_wall_gap_m)
        along_yaw = math.atan2(u[1], u[0])
        if kind == 0:
            xy = c + side * (width / 2.0 - wall_gap) * n
            if rng.random() < cfg.facing_across_share:
                yaw = math.atan2(-side * n[1], -side * n[0])
            else:
                yaw = along_yaw + (0.0 if _coin(rng) else math.pi)
            members = [(xy, yaw + rng.uniform(-jitter, jitter))]
        elif kind == 1:
            xy = c + side * (width / 2.0 - wall_gap) * n
            half = _uniform(rng, cfg.pair_gap_m) / 2.0
            members = [(xy - half * u, along_yaw + rng.uniform(-jitter, jitter)),
                       (xy + half * u, along_yaw + math.pi + rng.uniform(-jitter, jitter))]
        else:
            radius = _uniform(rng, cfg.corridor_group_radius_m)
            mid = c + side * (width / 2.0 - wall_gap - radius) * n
            phase = float(rng.uniform(0.0, 2.0 * math.pi))
            members = []
            for i in range(CORRIDOR_GROUP_SIZE):
                ang = phase + 2.0 * math.pi * i / CORRIDOR_GROUP_SIZE
                members.append((mid + radius * np.array([math.cos(ang), math.sin(ang)]), ang + math.pi))
        # the far edge of the group, measured from its wall, must leave the robot a way past
        extent = max(width / 2.0 - side * float((xy - c) @ n) for xy, _ in members) + task.person_radius_m
        if extent > max_extent:
            return []
        return [Person(float(xy[0]), float(xy[1]), _wrap(float(yaw))) for xy, yaw in members]

    def persons() -> tuple[list[Person], list[Obstacle]]:
        target = _count(rng, cfg.corridor_persons, cfg.max_persons)
        placed: list[Person] = []
        for _ in range(GROUP_ATTEMPTS):
            if len(placed) >= target:
                break
            members = group()
            if members and len(placed) + len(members) <= target and all(
                    _fits(layout, m, placed, cfg) for m in members):
                placed.extend(members)
        return placed, layout.obstacles

    return layout, persons


def _draw_doorway(rng: np.random.Generator, cfg: BuildingConfig, task: TaskParams) -> tuple[_Layout, _PersonsFn]:
    res = cfg.resolution_m
    w1, w2, h1, h2 = (_snap(_uniform(rng, cfg.doorway_room_m), res) for _ in range(4))
    t = _snap(cfg.door_wall_m, res)
    width, height = w1 + t + w2, max(h1, h2)
    door = _snap(_uniform(rng, cfg.door_width_m), res)
    lo = cfg.door_corner_margin_m
    hi = min(h1, h2) - cfg.door_corner_margin_m - door
    if hi < lo:
        raise _Reject("rooms too shallow for the door")
    y0 = _snap(_uniform(rng, (lo, hi)), res)
    y1 = y0 + door
    obstacles = [_rectangle(w1, 0.0, w1 + t, y0), _rectangle(w1, y1, w1 + t, height)]
    if h1 < height:
        obstacles.append(_rectangle(0.0, h1, w1, height))
    if h2 < height:
        obstacles.append(_rectangle(w1 + t, h2, width, height))
    layout = _Layout(width, height, obstacles)
    g = cfg.endpoint_wall_gap_m
    # the robot's centre crosses the wall's centre line at one of these points
    crossing = np.stack([np.full(DOOR_CROSSING_SAMPLES, w1 + t / 2.0),
                         np.linspace(y0 + task.robot_radius_m, y1 - task.robot_radius_m, DOOR_CROSSING_SAMPLES)], 1)
    detour = rng.random() < cfg.door_detour_share
    for _ in range(POINT_ATTEMPTS):
        start = rng.uniform((g, g), (w1 - g, h1 - g))
        goal = rng.uniform((w1 + t + g, g), (width - g, h2 - g))
        straight = math.dist(start, goal)
        # a lower bound of the way's length: from the start to the goal through the door
        through = np.min(np.hypot(*(crossing - start).T) + np.hypot(*(crossing - goal).T))
        if straight >= cfg.min_start_goal_m and (not detour or through - straight >= cfg.door_detour_m):
            break
    else:
        raise _Reject("no start-goal pair far enough apart")
    if _coin(rng):
        start, goal = goal, start
    layout.start, layout.goal = tuple(start), tuple(goal)
    layout.description = (f"two rooms {w1:.2f} x {h1:.2f} m and {w2:.2f} x {h2:.2f} m, "
                          f"a door {door:.2f} m wide in a {t:.2f} m wall")
    door_centre = np.array([w1 + t / 2.0, (y0 + y1) / 2.0])

    def persons() -> tuple[list[Person], list[Obstacle]]:
        placed: list[Person] = []
        if cfg.max_persons >= 1:
            for _ in range(GROUP_ATTEMPTS):
                side = 1.0 if _coin(rng) else -1.0
                dist = _uniform(rng, cfg.door_person_distance_m)
                ang = float(rng.uniform(-DOOR_PERSON_MAX_ANGLE_RAD, DOOR_PERSON_MAX_ANGLE_RAD))
                xy = door_centre + dist * np.array([side * math.cos(ang), math.sin(ang)])
                p = Person(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)))
                if _fits(layout, p, placed, cfg):
                    placed.append(p)
                    break
            else:
                raise _Reject("no place for the person at the door")
        target = len(placed) + _count(rng, cfg.doorway_extra_persons, cfg.max_persons - len(placed))

        def anywhere() -> np.ndarray:
            return rng.uniform((0.0, 0.0), (width, height))

        return _place_groups(rng, layout, target, anywhere, cfg.group_weights, cfg, placed), layout.obstacles

    return layout, persons


@dataclass
class _Seat:
    """Where a person works at a desk: the chair (its shape), the seat and the facing toward the desk."""

    chair: Obstacle
    seat: np.ndarray
    outward: np.ndarray  # unit vector from the desk toward the chair
    facing_rad: float


_Box = tuple[float, float, float, float]


def _office_unit(rows: bool, count: int, length: float, depth: float, chair: float, gap: float
                 ) -> tuple[list[tuple[float, float]], list[tuple[float, float, float]], _Box]:
    """One row or island in its own frame: desk centres, chairs (x, y, outward normal's yaw), footprint.

    A row puts ``count`` desks side by side along x, chairs on the -y side; an island puts desks
    back to back in pairs (one pair, or two side by side), chairs on both outer sides.
    """
    reach = depth / 2.0 + gap + chair / 2.0  # desk centre to chair centre
    if rows or count < 2:
        xs = [(i - (count - 1) / 2.0) * length for i in range(count)]
        desks = [(x, 0.0) for x in xs]
        chairs = [(x, -reach, -math.pi / 2.0) for x in xs]
        box = (-count * length / 2.0, -depth / 2.0 - gap - chair, count * length / 2.0, depth / 2.0)
        return desks, chairs, box
    xs = [0.0] if count < 4 else [-length / 2.0, length / 2.0]
    desks, chairs = [], []
    for x in xs:
        for side in (-1.0, 1.0):
            desks.append((x, side * depth / 2.0))
            chairs.append((x, side * (depth + gap + chair / 2.0), side * math.pi / 2.0))
    half_x = len(xs) * length / 2.0
    reach_y = depth + gap + chair
    return desks, chairs, (-half_x, -reach_y, half_x, reach_y)


def _draw_office(rng: np.random.Generator, cfg: BuildingConfig, task: TaskParams) -> tuple[_Layout, _PersonsFn]:
    res = cfg.resolution_m
    w, h = (_snap(_uniform(rng, cfg.office_room_m), res) for _ in range(2))
    length, depth = _uniform(rng, cfg.desk_length_m), _uniform(rng, cfg.desk_depth_m)
    chair, gap = _uniform(rng, cfg.chair_size_m), _uniform(rng, cfg.chair_gap_m)
    round_chairs = rng.random() < cfg.round_chair_share
    rows = rng.random() < cfg.office_row_share
    remaining = int(rng.integers(cfg.office_desks[0], cfg.office_desks[1] + 1))
    footprints: list[np.ndarray] = []
    desks: list[Obstacle] = []
    seats: list[_Seat] = []
    while remaining > 0:
        if rows:
            count = min(int(rng.integers(cfg.office_row_desks[0], cfg.office_row_desks[1] + 1)), remaining)
        else:
            count = int(rng.choice(np.asarray(ISLAND_DESKS)))
            count = count if count <= remaining else min(remaining, ISLAND_DESKS[0])
        remaining -= count
        unit_desks, unit_chairs, box = _office_unit(rows, count, length, depth, chair, gap)
        corners = np.array([[box[0], box[1]], [box[2], box[1]], [box[2], box[3]], [box[0], box[3]]])
        for _ in range(UNIT_ATTEMPTS):
            yaw = int(rng.integers(4)) * math.pi / 2.0 + float(rng.uniform(-cfg.office_yaw_jitter_rad,
                                                                           cfg.office_yaw_jitter_rad))
            c, s = math.cos(yaw), math.sin(yaw)
            rot = np.array([[c, s], [-s, c]])  # row vectors @ rot: turned by yaw
            centre = rng.uniform((0.0, 0.0), (w, h))
            poly = centre + corners @ rot
            inside = (poly[:, 0].min() >= cfg.aisle_m and poly[:, 1].min() >= cfg.aisle_m
                      and poly[:, 0].max() <= w - cfg.aisle_m and poly[:, 1].max() <= h - cfg.aisle_m)
            if inside and all(_convex_gap(poly, other) >= cfg.aisle_m for other in footprints):
                break
        else:
            raise _Reject("no place for a row or island of desks")
        footprints.append(poly)
        for dx, dy in unit_desks:
            xy = centre + np.array([dx, dy]) @ rot
            desks.append(Obstacle("rectangle", center=(float(xy[0]), float(xy[1])), size=(length, depth),
                                  yaw_rad=_wrap(yaw)))
        for cx, cy, out_yaw in unit_chairs:
            xy = centre + np.array([cx, cy]) @ rot
            outward = np.array([math.cos(out_yaw + yaw), math.sin(out_yaw + yaw)])
            centre_xy = (float(xy[0]), float(xy[1]))
            shape = (Obstacle("circle", center=centre_xy, radius_m=chair / 2.0) if round_chairs else
                     Obstacle("rectangle", center=centre_xy, size=(chair, chair), yaw_rad=_wrap(yaw)))
            seats.append(_Seat(shape, xy, outward, _wrap(out_yaw + yaw + math.pi)))
    layout = _Layout(w, h, desks + [s.chair for s in seats])
    # the door: a point just inside a wall, away from the corners (the wall strip is an aisle)
    at_door = rng.random() < cfg.office_door_share
    side = int(rng.integers(4))
    along = _uniform(rng, (cfg.aisle_m, (w if side < 2 else h) - cfg.aisle_m))
    inset = cfg.office_door_inset_m
    door = np.array([(along, inset), (along, h - inset), (inset, along), (w - inset, along)][side])
    in_aisle = cfg.aisle_m / 2.0

    def aisle_point() -> np.ndarray:
        for _ in range(POINT_ATTEMPTS):
            xy = rng.uniform((0.0, 0.0), (w, h))
            if layout.clearance(xy) >= max(in_aisle, cfg.endpoint_wall_gap_m):
                return xy
        raise _Reject("no free point in the aisles")

    for _ in range(POINT_ATTEMPTS):
        start, goal = (door if at_door else aisle_point()), aisle_point()
        if math.dist(start, goal) >= cfg.min_start_goal_m:
            break
    else:
        raise _Reject("no start-goal pair far enough apart")
    if _coin(rng):
        start, goal = goal, start
    layout.start, layout.goal = tuple(start), tuple(goal)
    layout.description = (f"office {w:.2f} x {h:.2f} m, {len(desks)} desks in {'rows' if rows else 'islands'}"
                          + (", start or goal at the door" if at_door else ""))

    def persons() -> tuple[list[Person], list[Obstacle]]:
        target = _count(rng, cfg.office_persons, min(cfg.max_persons, len(seats)))
        placed: list[Person] = []
        taken: set[int] = set()
        for i in rng.permutation(len(seats)):
            if len(placed) >= target:
                break
            seat = seats[int(i)]
            standing = rng.random() < cfg.standing_share
            xy = seat.seat + (_uniform(rng, cfg.standing_extra_m) if standing else 0.0) * seat.outward
            p = Person(float(xy[0]), float(xy[1]),
                       _wrap(seat.facing_rad + rng.uniform(-cfg.facing_jitter_rad, cfg.facing_jitter_rad)))
            others = desks + [s.chair for k, s in enumerate(seats) if k not in taken and k != int(i)]
            if _fits(layout, p, placed, cfg, others):
                placed.append(p)
                taken.add(int(i))
        if target > 0 and not placed:
            raise _Reject("nobody fits at a desk")
        return placed, desks + [s.chair for k, s in enumerate(seats) if k not in taken]

    return layout, persons


def _draw_lobby(rng: np.random.Generator, cfg: BuildingConfig, task: TaskParams) -> tuple[_Layout, _PersonsFn]:
    res = cfg.resolution_m
    w, h = (_snap(_uniform(rng, cfg.lobby_room_m), res) for _ in range(2))
    target = int(rng.integers(cfg.lobby_pillars[0], cfg.lobby_pillars[1] + 1))
    pillars: list[tuple[np.ndarray, float, Obstacle]] = []  # centre, circumscribed radius, shape
    for _ in range(PILLAR_ATTEMPTS):
        if len(pillars) >= target:
            break
        size = _uniform(rng, cfg.pillar_size_m)
        round_pillar = rng.random() < cfg.round_pillar_share
        reach = size if round_pillar else size * math.sqrt(2.0)
        lo = cfg.pillar_gap_m + size
        if w - lo <= lo or h - lo <= lo:
            continue
        c = rng.uniform((lo, lo), (w - lo, h - lo))
        if all(float(np.hypot(*(c - q))) - reach - r >= cfg.pillar_gap_m for q, r, _ in pillars):
            xy = (float(c[0]), float(c[1]))
            shape = (Obstacle("circle", center=xy, radius_m=size) if round_pillar else
                     Obstacle("rectangle", center=xy, size=(2.0 * size, 2.0 * size)))
            pillars.append((c, reach, shape))
    if len(pillars) < cfg.lobby_pillars[0]:
        raise _Reject("not enough room for the pillars")
    layout = _Layout(w, h, [p[2] for p in pillars])
    g, band = cfg.endpoint_wall_gap_m, max(cfg.lobby_endpoint_band_m, cfg.endpoint_wall_gap_m)
    across = int(rng.integers(2))  # 0: from the wall x = 0 to x = w; 1: from y = 0 to y = h
    size_a, size_b = (w, h) if across == 0 else (h, w)
    for _ in range(POINT_ATTEMPTS):
        a0, a1 = _uniform(rng, (g, band)), _uniform(rng, (size_a - band, size_a - g))
        b0, b1 = _uniform(rng, (g, size_b - g)), _uniform(rng, (g, size_b - g))
        start, goal = ((a0, b0), (a1, b1)) if across == 0 else ((b0, a0), (b1, a1))
        if min(layout.clearance(start), layout.clearance(goal)) >= g:
            break
    else:
        raise _Reject("no free start and goal across the lobby")
    if _coin(rng):
        start, goal = goal, start
    layout.start, layout.goal = start, goal
    layout.description = f"lobby {w:.2f} x {h:.2f} m with {len(pillars)} pillars"
    centre = _line_or_anywhere(rng, layout, cfg)

    def persons() -> tuple[list[Person], list[Obstacle]]:
        count = _count(rng, cfg.lobby_persons, cfg.max_persons)
        return _place_groups(rng, layout, count, centre, cfg.lobby_group_weights, cfg), layout.obstacles

    return layout, persons


# Kinds whose scenes are turned by a random multiple of 90 degrees (the rooms and lobbies are
# drawn symmetrically already).
_TURNED = ("corridor", "doorway")
_DRAW = {"room_near_walls": _draw_room_near_walls, "corridor": _draw_corridor, "doorway": _draw_doorway,
         "office": _draw_office, "lobby": _draw_lobby}


def _generate(kind: str, rng: np.random.Generator, name: str, cfg: BuildingConfig, task: TaskParams) -> Scenario:
    crowd = cfg.crowd if cfg.crowd is not None else CrowdParams()
    where = f"{kind}_scene({name!r})"
    last = "no attempt"
    for _ in range(cfg.max_attempts):
        try:
            layout, draw_persons = _DRAW[kind](rng, cfg, task)
            bare, bare_obstacles = None, None
            for _redraw in range(PERSON_REDRAWS):
                persons, obstacles = draw_persons()
                if bare is None or bare_obstacles != obstacles:
                    bare = replace(layout, obstacles=obstacles, persons=[]).scenario(name, cfg, crowd)
                    bare_obstacles = list(obstacles)
                # the same map, with the persons in the world frame
                check = replace(layout, obstacles=obstacles, persons=persons).scenario(
                    name, cfg, crowd, static_map=bare.static_map)
                if passable(check, task):
                    break
            else:
                raise _Reject("the persons block the way")
            final = replace(layout, obstacles=obstacles, persons=persons)
            turns = int(rng.integers(4)) if kind in _TURNED and cfg.random_orientation else 0
            same_frame = turns == 0 and tuple(cfg.offset_m) == (0.0, 0.0)
            scene = final.turned(turns).scenario(name, cfg, crowd, static_map=bare.static_map if same_frame else None)
            scene.validate(where, task)
            if not same_frame and not passable(scene, task):  # a guard: the raster should not change
                raise _Reject("the persons block the way in the world frame")
            return _walking(rng, scene, cfg, task).validate(where, task)
        except _Reject as exc:
            last = str(exc)
        except ScenarioError as exc:
            last = str(exc)
    raise RuntimeError(f"{where}: no valid scene in {cfg.max_attempts} attempts; the last failed: {last}")


def _walking(rng: np.random.Generator, scene: Scenario, cfg: BuildingConfig, task: TaskParams) -> Scenario:
    """In a share ``moving_share`` of the scenes, the persons walk to goals they see (module docstring)."""
    base = cfg.crowd if cfg.crowd is not None else CrowdParams()
    if rng.random() >= cfg.moving_share or not scene.persons:
        return scene if scene.crowd == base else replace(scene, crowd=base)
    speed = _uniform(rng, cfg.moving_speed_mps)
    crowd = replace(base, model=cfg.moving_model, preferred_speed_mps=speed)
    xmin, ymin, xmax, ymax = scene.bounds()
    world = scene.static_map
    ends = np.array([scene.start, scene.goal])
    persons = []
    for p in scene.persons:
        here = np.array([p.x, p.y])
        cand = rng.uniform((xmin, ymin), (xmax, ymax), size=(WALKING_GOAL_CANDIDATES, 2))
        ok = np.hypot(*(cand - here).T) >= cfg.moving_goal_min_m
        ok &= np.min(np.linalg.norm(cand[:, None, :] - ends[None], axis=-1), axis=1) >= cfg.endpoint_clearance_m
        if world is not None:
            ok &= world.clearance_m(cand) >= cfg.person_wall_gap_m
            # a straight walk: ORCA avoids the walls but plans no way around them
            ok &= world.segments_free(np.broadcast_to(here, cand.shape), cand,
                                      max(0.0, cfg.person_wall_gap_m - _slack(cfg)))
        hits = np.flatnonzero(ok)
        if len(hits) == 0:
            persons.append(p)  # nowhere to go: it stands
            continue
        goal = cand[hits[0]]
        heading = math.atan2(goal[1] - p.y, goal[0] - p.x)
        persons.append(Person(p.x, p.y, heading, speed * math.cos(heading), speed * math.sin(heading),
                              (float(goal[0]), float(goal[1]))))
    return replace(scene, persons=tuple(persons), crowd=crowd,
                   description=f"{scene.description}; persons walk at {speed:.2f} m/s")


# --- public generators ----------------------------------------------------------------------------

def room_near_walls_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
                          task: TaskParams = TaskParams()) -> Scenario:
    """The paper's 15 m room; in a share ``near_wall_share`` start and/or goal stand 0.3-0.8 m from a wall."""
    return _generate("room_near_walls", rng, name, cfg, task)


def corridor_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
                   task: TaskParams = TaskParams()) -> Scenario:
    """A straight or L-shaped corridor with closed ends, people standing along its walls."""
    return _generate("corridor", rng, name, cfg, task)


def doorway_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
                  task: TaskParams = TaskParams()) -> Scenario:
    """Two rooms joined by one door, start in one and goal in the other, a person near the door."""
    return _generate("doorway", rng, name, cfg, task)


def office_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
                 task: TaskParams = TaskParams()) -> Scenario:
    """A room with rows or islands of desks and chairs, people at desks, start and goal in the aisles."""
    return _generate("office", rng, name, cfg, task)


def lobby_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
                task: TaskParams = TaskParams()) -> Scenario:
    """A large room with pillars and groups of people, start and goal across it."""
    return _generate("lobby", rng, name, cfg, task)


def free_scene(rng: np.random.Generator, name: str, cfg: BuildingConfig = DEFAULT_CONFIG,
               task: TaskParams = TaskParams(), seed: int | None = None) -> Scenario:
    """The free-space scene :func:`random_scene` (``cfg.free``), renamed, moved to ``cfg.offset_m``,
    its persons walking in a share ``moving_share``.

    :param seed: the random_scene seed; None draws one from ``rng`` (in TRAIN_SEEDS)
    """
    if seed is None:
        seed = int(rng.integers(TRAIN_SEEDS.start, TRAIN_SEEDS.stop))
    free = cfg.free
    if free.max_persons > cfg.max_persons:
        free = replace(free, max_persons=cfg.max_persons, min_persons=min(free.min_persons, cfg.max_persons))
    scene = replace(random_scene(seed, free, task), name=name)
    if tuple(cfg.offset_m) != (0.0, 0.0):
        room = scene.room if scene.room is not None else PAPER_ROOM
        layout = _Layout(room.width_m, room.height_m, list(scene.obstacles), scene.start, scene.goal,
                         list(scene.persons), scene.description)
        scene = layout.scenario(name, cfg, scene.crowd).validate(f"free_scene({name!r})", task)
    scene = replace(scene, crowd=cfg.crowd if cfg.crowd is not None else CrowdParams())
    return _walking(rng, scene, cfg, task).validate(f"free_scene({name!r})", task)


SCENE_GENERATORS: dict[str, Callable[..., Scenario]] = {
    "room_near_walls": room_near_walls_scene,
    "corridor": corridor_scene,
    "doorway": doorway_scene,
    "office": office_scene,
    "lobby": lobby_scene,
    "free": free_scene,
}


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    return int(seed)


def building_kind(seed: int, cfg: BuildingConfig = DEFAULT_CONFIG) -> str:
    """The kind :func:`building_scene` gives ``seed`` when no kind is asked for (``cfg.kind_weights``)."""
    rng = np.random.default_rng([_check_seed(seed), KIND_CHOICE_STREAM])
    return BUILDING_KINDS[int(rng.choice(len(BUILDING_KINDS), p=_weights(cfg.kind_weights)))]


def building_scene(seed: int, kind: str | None = None, cfg: BuildingConfig = DEFAULT_CONFIG,
                   task: TaskParams = TaskParams()) -> Scenario:
    """The scene of ``kind`` named by ``seed``, ``{kind}_{seed}``; always passes :meth:`Scenario.validate`.

    :param seed: any non-negative integer; see TRAIN_SEEDS, VALIDATION_SEEDS and EVAL_SEEDS
    :param kind: one of :data:`BUILDING_KINDS`; None: drawn from the seed with ``cfg.kind_weights``
    :param cfg: the distribution's knobs
    :param task: robot radius, person radius and clearances for validation
    :raises RuntimeError: when no valid scene is found in ``cfg.max_attempts`` draws
    """
    seed = _check_seed(seed)
    if kind is None:
        kind = building_kind(seed, cfg)
    if kind not in KIND_STREAM:
        raise ValueError(f"unknown building kind {kind!r}; expected one of {', '.join(BUILDING_KINDS)}")
    rng = np.random.default_rng([seed, KIND_STREAM[kind]])
    name = f"{kind}_{seed}"
    if kind == "free":
        return free_scene(rng, name, cfg, task, seed=seed)
    return SCENE_GENERATORS[kind](rng, name, cfg, task)


def building_suite(count: int, first_seed: int = EVAL_SEEDS.start, kinds: Sequence[str] | None = None,
                   cfg: BuildingConfig = DEFAULT_CONFIG, task: TaskParams = TaskParams()) -> list[Scenario]:
    """``count`` scenes of consecutive seeds from ``first_seed`` (default: the evaluation range).

    :param kinds: None: each seed's kind is drawn with ``cfg.kind_weights``; else scene i is of
        kind ``kinds[i % len(kinds)]`` (a balanced suite)
    """
    if kinds is not None and len(kinds) == 0:
        raise ValueError("kinds must not be empty (None draws them)")
    return [building_scene(first_seed + i, None if kinds is None else kinds[i % len(kinds)], cfg, task)
            for i in range(count)]


class BuildingSampler:
    """Draws training scenes: a callable ``sampler(rng) -> Scenario`` for an environment's reset.

    :param cfg: the distribution's knobs
    :param seeds: the seed range to draw from (default: TRAIN_SEEDS, never a held-out range)
    """

    def __init__(self, cfg: BuildingConfig = DEFAULT_CONFIG, seeds: range = TRAIN_SEEDS) -> None:
        if seeds.step != 1 or len(seeds) == 0:
            raise ValueError("seeds must be a non-empty range with step 1")
        for held_out in (EVAL_SEEDS, VALIDATION_SEEDS):
            if seeds.start < held_out.stop and held_out.start < seeds.stop:
                raise ValueError("training seeds overlap a held-out (evaluation or validation) range")
        self.cfg = cfg
        self.seeds = seeds

    def __call__(self, rng: np.random.Generator) -> Scenario:
        """A scene drawn with ``rng`` (the environment's seeded generator)."""
        return building_scene(int(self.seeds.start + rng.integers(len(self.seeds))), None, self.cfg)
