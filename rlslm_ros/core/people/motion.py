"""Motion models for walking people: who moves where while the robot takes a step.

A crowd is k persons, each a row ``(x, y, yaw, vx, vy)`` (metres, radians, m/s, one world frame),
with an optional goal ``(gx, gy)`` (a NaN row: no goal), among static obstacles given as polygons
(each an (m, 2) array of vertices, closed implicitly, the blocked side on each edge's left: an
island counter-clockwise, the boundary around free space clockwise, as
:meth:`rlslm_ros.core.world.StaticMap.obstacle_polygons` gives them). :func:`make_crowd` builds a
:class:`Crowd` for one of :data:`MOTION_MODELS`:

``static``
    Nobody moves; the reported velocities are zero.
``constant_velocity``
    Each person keeps its scenario velocity. When its straight move would take its centre across
    an obstacle edge from outside, it bounces specularly there (the velocity is mirrored about the
    edge) and walks on for the rest of the step, so a centre never enters a polygon. Persons do
    not interact with each other or with the robot.
``orca``
    Optimal reciprocal collision avoidance (van den Berg et al. 2011) through Python-RVO2
    (``import rvo2``), set up as in CrowdNav (Chen et al., ICRA 2019, ``crowd_sim/envs/policy/
    orca.py``): neighbour distance 10 m, 10 neighbours, time horizons 5 s, RVO2 radius = body
    radius + 0.01 m, maximum speed = the person's preferred speed, preferred velocity toward the
    goal at the preferred speed, slowing down linearly over the last metre (the unit vector is used
    only farther than 1 m). The polygons are RVO2 obstacles.
``social_force``
    The social force model (Helbing and Molnar 1995, in the extended form of Moussaid et al. as
    implemented by ``pysocialforce`` 1.1.2) with the library's default force constants, and each
    polygon edge as one of its line obstacles.

Goal-directed models (``orca``, ``social_force``): a person with a goal walks to it at
``preferred_speed_mps``; a person without one keeps its current velocity as preferred velocity
(under social force: walks toward a point :data:`FAR_GOAL_M` along its initial velocity), at
its own speed. ``goal_behaviour="stop"``: at the goal (within :data:`GOAL_REACHED_M`) the
preferred velocity is zero and the person stays; under ORCA it still gives way to others (and
walks back when pushed off its goal, as in CrowdNav), under social force the library holds it
still (see below).

The robot. With ``robot_visible`` the persons see and avoid it: under ORCA it is one more RVO2
agent, under social force one more pedestrian; its position and velocity are set from the
arguments of :meth:`Crowd.advance` at every sub-step (it moves linearly at ``robot_velocity``
from ``robot_xy`` during the call) and the model never moves it. When no ``robot_xy`` is given
the robot is absent (the RVO2 agent is parked at :data:`ROBOT_PARKING_XY`, far beyond any
neighbour distance). With an invisible robot (CrowdNav's standard test setting, the default)
nobody reacts to it.

Time. :meth:`Crowd.advance` moves the crowd by any positive duration in sub-steps of
``time_step_s`` (0.25 s, CrowdNav's ORCA step), the last one shorter, and returns a
:class:`Segment` of the positions at the sub-step boundaries: the motion between two rows is
linear (exactly so for the ORCA and social-force integrators; for constant velocity the instants
of wall bounces are extra rows). :func:`min_distance_during` gives the exact closest approach of
a linearly moving robot to each person over a segment, for swept collision checks.

Social force: the integration and the library's quirks. ``pysocialforce`` integrates with a
semi-implicit Euler step of width h (``sim.peds.step_width``, set here to each sub-step's
width): ``v' = cap(v + h F)``, ``x' = x + h v'``, where the goal term of F is
``(v0 e - v) / tau``, e the unit vector to the goal, v0 the desired speed and tau the
relaxation time (``[desired_force] relaxation_time = 0.5`` s in its default config, kept as
:attr:`CrowdParams.relaxation_time_s`). Starting from rest in free space,
``|v_n| = v0 (1 - (1 - h/tau)^n)``, the Euler form of ``v0 (1 - exp(-t/tau))``. The library takes
the desired speed and the speed cap both from ``max_speeds`` (1.3 times the *initial* speed,
zero for a pedestrian that starts at rest); they are set here before every sub-step to the
preferred speed (times the distance to the goal over the last metre, as for ORCA). The library
zeroes the velocity of a pedestrian within 0.5 m of its goal; it is given a goal 0.5 m beyond the
real one along the same direction, and the real goal once it has arrived (so it then stands
still, and social forces no longer move it). Its body radius for the wall force is set to
``person_radius_m`` (library default 0.35 m); its pedestrian-pedestrian forces know no radii, so
``robot_radius_m`` does not enter, and walls repel but do not block: unlike ORCA and constant
velocity, social force does not guarantee that nobody walks into a polygon. Importing the
library sets the root logger to DEBUG and writes ``file.log`` into the working directory;
:func:`load_pysocialforce` contains that.

Everything is deterministic given the inputs and the seed (which drives ORCA's tiny symmetry
breaking noise, :attr:`CrowdParams.symmetry_noise`, as in RVO2's examples).
"""

from __future__ import annotations

import copy as _copy
import dataclasses
import logging
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "MOTION_MODELS",
    "GOAL_BEHAVIOURS",
    "CrowdParams",
    "Segment",
    "Crowd",
    "CrowdObstacles",
    "prepare_obstacles",
    "make_crowd",
    "min_distance_during",
    "load_pysocialforce",
    "social_force_simulator",
    "social_force_default_relaxation_time_s",
]

MOTION_MODELS = ("static", "constant_velocity", "orca", "social_force")
GOAL_BEHAVIOURS = ("stop",)

# A person faces its velocity when moving faster than this (m/s), else keeps its yaw.
YAW_SPEED_MPS = 0.1
# A person is at its goal within this distance (m): its preferred velocity is then zero.
GOAL_REACHED_M = 0.01
# Goal-directed persons slow down linearly over this last distance to the goal (m; CrowdNav).
SLOWDOWN_DISTANCE_M = 1.0
# CrowdNav gives RVO2 each body radius plus this margin (m).
RVO2_RADIUS_MARGIN_M = 0.01
# Where the RVO2 robot agent waits while no robot is given (m): beyond every neighbour distance.
ROBOT_PARKING_XY = (1.0e6, 1.0e6)
# Social force: a person without a goal walks toward a point this far along its initial velocity (m).
FAR_GOAL_M = 1.0e4
# pysocialforce zeroes a pedestrian's velocity this close to its goal (m, hard-coded in PedState.step).
SF_LIBRARY_STOP_M = 0.5
# Constant velocity: a bounce stops this short of the edge (m), so a centre never lands on it ...
BOUNCE_BACKOFF_M = 1e-9
# ... and at most this many bounces are followed in one sub-step (a person then stops there).
MAX_BOUNCES = 16
# Sub-step count tolerance: dt within this fraction of a whole number of steps needs no extra one.
_SUBSTEP_SLACK = 1e-9


@dataclass(frozen=True)
class CrowdParams:
    """How the persons move.

    :param model: one of :data:`MOTION_MODELS`
    :param person_radius_m: body radius of a person (m)
    :param preferred_speed_mps: walking speed of a person toward its goal (m/s); a person without
        a goal keeps the speed of its scenario velocity
    :param time_step_s: the models' internal step (s); CrowdNav's ORCA uses 0.25 s
    :param robot_visible: whether the persons see and avoid the robot (CrowdNav's standard test
        setting is an invisible robot)
    :param robot_radius_m: body radius of the robot (m), as the persons see it (ORCA)
    :param neighbor_dist_m: ORCA: how far an agent looks for neighbours (m)
    :param max_neighbors: ORCA: how many neighbours it considers
    :param time_horizon_s: ORCA: time horizon for other agents (s)
    :param time_horizon_obst_s: ORCA: time horizon for obstacles (s)
    :param goal_behaviour: what a person does at its goal, one of :data:`GOAL_BEHAVIOURS`;
        ``"stop"``: its preferred velocity becomes zero and it stays
    :param relaxation_time_s: social force: relaxation time tau of the goal force (s); the default
        is pysocialforce's default config (``[desired_force] relaxation_time``)
    :param symmetry_noise: ORCA: a seeded random vector of this length relative to the preferred
        speed is added to every non-zero preferred velocity, to break exact symmetries (RVO2's
        examples do this); 0 reproduces CrowdNav exactly
    """

    model: str = "static"
    person_radius_m: float = 0.3
    preferred_speed_mps: float = 1.0
    time_step_s: float = 0.25
    robot_visible: bool = False
    robot_radius_m: float = 0.3
    neighbor_dist_m: float = 10.0
    max_neighbors: int = 10
    time_horizon_s: float = 5.0
    time_horizon_obst_s: float = 5.0
    goal_behaviour: str = "stop"
    relaxation_time_s: float = 0.5
    symmetry_noise: float = 1e-4

    def __post_init__(self) -> None:
        if self.model not in MOTION_MODELS:
            raise ValueError(f"CrowdParams.model must be one of {MOTION_MODELS}, got {self.model!r}")
        if self.goal_behaviour not in GOAL_BEHAVIOURS:
            raise ValueError(
                f"CrowdParams.goal_behaviour must be one of {GOAL_BEHAVIOURS}, got {self.goal_behaviour!r}"
            )
        if not isinstance(self.robot_visible, bool):
            raise ValueError(f"CrowdParams.robot_visible must be a bool, got {self.robot_visible!r}")
        if isinstance(self.max_neighbors, bool) or not isinstance(self.max_neighbors, int) or self.max_neighbors < 1:
            raise ValueError(f"CrowdParams.max_neighbors must be an int >= 1, got {self.max_neighbors!r}")
        for field in dataclasses.fields(self):
            if field.name in ("model", "goal_behaviour", "robot_visible", "max_neighbors"):
                continue
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"CrowdParams.{field.name} must be a finite number, got {value!r}")
            if field.name == "symmetry_noise":
                if value < 0:
                    raise ValueError(f"CrowdParams.symmetry_noise must be >= 0, got {value!r}")
            elif value <= 0:
                raise ValueError(f"CrowdParams.{field.name} must be > 0, got {value!r}")


@dataclass(frozen=True, eq=False)
class Segment:
    """Positions of the persons during one interval, linear between consecutive rows.

    :param times_s: shape (n + 1,), the crowd's clock (s) at the sub-step boundaries (and, for
        constant velocity, at wall bounces), increasing; the first row is the start
    :param positions_m: shape (n + 1, k, 2), each person's (x, y) (m) at those times
    """

    times_s: np.ndarray
    positions_m: np.ndarray

    @property
    def duration_s(self) -> float:
        """Length of the interval (s)."""
        return float(self.times_s[-1] - self.times_s[0])

    def positions_at(self, t_s: float) -> np.ndarray:
        """Each person's (x, y) (m) at crowd time ``t_s`` (clamped to the interval), shape (k, 2)."""
        t = min(max(float(t_s), float(self.times_s[0])), float(self.times_s[-1]))
        j = int(np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, max(len(self.times_s) - 2, 0)))
        if len(self.times_s) == 1:
            return self.positions_m[0].copy()
        t0, t1 = self.times_s[j], self.times_s[j + 1]
        s = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
        return self.positions_m[j] + s * (self.positions_m[j + 1] - self.positions_m[j])


# ---------------------------------------------------------------------------------------------
# pysocialforce, contained


_pysocialforce: Any = None


def load_pysocialforce() -> Any:
    """Import ``pysocialforce`` once, without letting it change the logging configuration.

    Importing it sets the root logger to DEBUG, adds a console handler and a ``file.log`` handler
    in the current directory, and imports matplotlib while that handler is on. It is imported here
    inside a temporary working directory with logging disabled, and the root logger's level and
    handlers are restored afterwards. Not thread-safe on the first call (it changes the working
    directory for the import).

    :return: the ``pysocialforce`` module (``load_pysocialforce().Simulator`` is its simulator)
    """
    global _pysocialforce  # a cached import, not crowd state
    if _pysocialforce is not None:
        return _pysocialforce
    loggers = [logging.getLogger(), logging.getLogger("root")]
    saved = [(lg, lg.level, list(lg.handlers)) for lg in loggers]
    cwd = os.getcwd()
    disabled = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)  # its FileHandler("file.log") would otherwise land in the caller's directory
        try:
            import pysocialforce
        finally:
            os.chdir(cwd)
            for lg, level, handlers in saved:
                for handler in list(lg.handlers):
                    if handler not in handlers:
                        lg.removeHandler(handler)
                        handler.close()
                lg.setLevel(level)
            logging.disable(disabled)
    _pysocialforce = pysocialforce
    return _pysocialforce


def social_force_simulator(state: Any, polygons: Sequence[Any] = ()) -> Any:
    """A ``pysocialforce`` simulator of pedestrians ``state`` among walls: each polygon edge one of
    its line obstacles.

    The library samples each line at 10 points per metre, rounded down, so an edge shorter than
    0.1 m (a map outline's corner cut) would get no point and break its obstacle force; such an
    edge keeps its two end points.

    :param state: shape (n, 6): x, y, vx, vy, goal x, goal y per pedestrian
    :param polygons: (m, 2) vertex arrays, closed implicitly
    """
    psf = load_pysocialforce()
    lines = []
    for poly in polygons:
        pts = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        for a, b in zip(pts, np.roll(pts, -1, axis=0), strict=True):
            lines.append([float(a[0]), float(b[0]), float(a[1]), float(b[1])])  # startx, endx, starty, endy
    sim = psf.Simulator(np.asarray(state, dtype=np.float64).reshape(-1, 6), obstacles=lines or None)
    sim.env._obstacles = [pts if len(pts) else np.array([[ln[0], ln[2]], [ln[1], ln[3]]])
                          for pts, ln in zip(sim.env.obstacles, lines, strict=True)]
    return sim


def social_force_default_relaxation_time_s() -> float:
    """pysocialforce's default relaxation time tau (s), read from its default config."""
    psf = load_pysocialforce()
    return float(psf.utils.DefaultConfig().sub_config("desired_force")("relaxation_time"))


# ---------------------------------------------------------------------------------------------
# Geometry


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _normalise_polygons(obstacles: Sequence[Any]) -> tuple[np.ndarray, ...]:
    polygons = []
    for i, poly in enumerate(obstacles):
        arr = np.array(poly, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 2:
            raise ValueError(f"obstacle {i}: expected an (m, 2) vertex array with m >= 2, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"obstacle {i}: vertices must be finite")
        # Kept as given: the blocked side is on each edge's left (RVO2's convention), so a
        # clockwise outline is a boundary around free space (a room's walls seen from inside).
        arr.setflags(write=False)
        polygons.append(arr)
    return tuple(polygons)


def _edges(polygons: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Start points (E, 2) and edge vectors (E, 2) of all polygon edges (each closed implicitly)."""
    if not polygons:
        return np.zeros((0, 2)), np.zeros((0, 2))
    starts = np.concatenate(polygons, axis=0)
    ends = np.concatenate([np.roll(p, -1, axis=0) for p in polygons], axis=0)
    vec = ends - starts
    keep = np.any(vec != 0.0, axis=1)
    return starts[keep], vec[keep]


class CrowdObstacles(NamedTuple):
    """Obstacle polygons checked and prepared once, to share between crowds on the same map
    (:func:`prepare_obstacles`)."""

    polygons: tuple[np.ndarray, ...]
    edge_start: np.ndarray  # (E, 2), m
    edge_vec: np.ndarray  # (E, 2), m


def prepare_obstacles(obstacles: Sequence[Any] | CrowdObstacles) -> CrowdObstacles:
    """Polygons (each an (m, 2) vertex array, m >= 2, closed implicitly, the blocked side on each
    edge's left) as a :class:`CrowdObstacles`; one given as such is returned as it is.

    :raises ValueError: for a polygon that is not an (m, 2) array of finite vertices
    """
    if isinstance(obstacles, CrowdObstacles):
        return obstacles
    polygons = _normalise_polygons(obstacles)
    return CrowdObstacles(polygons, *_edges(polygons))


def min_distance_during(robot_from_xy: Any, robot_to_xy: Any, segment: Segment) -> np.ndarray:
    """Smallest distance between a linearly moving robot and each person over a segment.

    The robot moves at constant velocity from ``robot_from_xy`` (at the segment's first time) to
    ``robot_to_xy`` (at its last); each person moves linearly between consecutive rows of the
    segment. Per sub-interval the squared distance is a quadratic in t, minimised exactly (its
    vertex, clamped to the sub-interval).

    :param robot_from_xy: (x, y) of the robot at the start (m)
    :param robot_to_xy: (x, y) of the robot at the end (m)
    :param segment: the persons' motion, e.g. from :meth:`Crowd.advance`
    :return: shape (k,), the minimum centre distance (m) to each person
    """
    a = np.asarray(robot_from_xy, dtype=np.float64).reshape(2)
    b = np.asarray(robot_to_xy, dtype=np.float64).reshape(2)
    times = np.asarray(segment.times_s, dtype=np.float64)
    pos = np.asarray(segment.positions_m, dtype=np.float64)
    span = float(times[-1] - times[0])
    frac = (times - times[0]) / span if span > 0 else np.zeros_like(times)
    robot = a + frac[:, None] * (b - a)  # (n + 1, 2)
    rel = pos - robot[:, None, :]  # (n + 1, k, 2)
    if len(times) == 1:
        return np.linalg.norm(rel[0], axis=-1)
    d0 = rel[:-1]
    w = rel[1:] - d0
    ww = np.sum(w * w, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(ww > 0, -np.sum(d0 * w, axis=-1) / ww, 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = d0 + s[..., None] * w
    return np.min(np.linalg.norm(closest, axis=-1), axis=0)


# ---------------------------------------------------------------------------------------------
# The crowd


def _as_xy(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite (x, y) pair, got {value!r}")
    return arr


class Crowd:
    """Persons moving under one motion model. Build it with :func:`make_crowd`."""

    def __init__(
        self,
        persons: Any,
        goals: Any,
        params: CrowdParams,
        obstacles: Sequence[Any] | CrowdObstacles = (),
        seed: int = 0,
    ) -> None:
        if not isinstance(params, CrowdParams):
            raise TypeError(f"params must be a CrowdParams, got {type(params).__name__}")
        arr = np.array(persons, dtype=np.float64)
        if arr.size == 0:
            arr = arr.reshape(0, 5)
        if arr.ndim != 2 or arr.shape[1] != 5:
            raise ValueError(f"persons must have shape (k, 5): x, y, yaw, vx, vy; got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("persons must be finite")
        k = arr.shape[0]
        if goals is None:
            goal_arr = np.full((k, 2), np.nan)
        else:
            goal_arr = np.array(goals, dtype=np.float64)
            if goal_arr.size == 0:
                goal_arr = goal_arr.reshape(0, 2)
            if goal_arr.shape != (k, 2):
                raise ValueError(f"goals must have shape ({k}, 2) (a NaN row: no goal), got {goal_arr.shape}")
            if np.any(np.isnan(goal_arr).any(axis=1) != np.isnan(goal_arr).all(axis=1)) or np.any(np.isinf(goal_arr)):
                raise ValueError("goals: each row must be finite, or all NaN for no goal")
        self._params = params
        self._polygons, self._edge_start, self._edge_vec = prepare_obstacles(obstacles)
        self._pos = arr[:, 0:2].copy()
        self._yaw = arr[:, 2].copy()
        self._vel = arr[:, 3:5].copy()
        self._goal = goal_arr
        self._has_goal = ~np.isnan(goal_arr[:, 0])
        own_speed = np.linalg.norm(self._vel, axis=1)
        # Preferred speed: toward the goal, or the person's own speed along its velocity.
        self._speed = np.where(self._has_goal, params.preferred_speed_mps, own_speed)
        with np.errstate(invalid="ignore", divide="ignore"):
            heading = np.where(own_speed[:, None] > 0, self._vel / own_speed[:, None], 0.0)
        self._free_vel = self._vel.copy()  # preferred velocity of a person without a goal
        self._far_goal = self._pos + FAR_GOAL_M * heading
        if params.model == "static":
            self._vel[:] = 0.0
        self._time = 0.0
        self._rng = np.random.default_rng(seed)
        self._backend: Any = None
        self._build_backend()

    # -- public state ---------------------------------------------------------------------------

    @property
    def params(self) -> CrowdParams:
        """The motion parameters."""
        return self._params

    @property
    def time_s(self) -> float:
        """The crowd's clock (s): the total duration advanced so far."""
        return self._time

    @property
    def obstacles(self) -> tuple[np.ndarray, ...]:
        """The obstacle polygons (read-only arrays, the blocked side on each edge's left)."""
        return self._polygons

    def __len__(self) -> int:
        return self._pos.shape[0]

    def state(self) -> np.ndarray:
        """A copy of the persons, shape (k, 5): x, y, yaw, vx, vy."""
        return np.column_stack([self._pos, self._yaw, self._vel])

    def goals(self) -> np.ndarray:
        """A copy of the goals, shape (k, 2); a NaN row is a person without a goal."""
        return self._goal.copy()

    # -- stepping -------------------------------------------------------------------------------

    def advance(self, dt_s: float, robot_xy: Any = None, robot_velocity: Any = None) -> Segment:
        """Move everyone by ``dt_s``.

        :param dt_s: any positive duration (s), done in sub-steps of ``time_step_s``, the last shorter
        :param robot_xy: the robot's (x, y) (m) at the start; only used when ``robot_visible``
            (None: no robot)
        :param robot_velocity: the robot's (vx, vy) (m/s) during the interval (None: standing)
        :return: the persons' positions at the sub-step boundaries
        """
        dt = float(dt_s)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"advance: dt_s must be a positive finite number, got {dt_s!r}")
        robot = None
        if self._params.robot_visible and robot_xy is not None:
            rv = np.zeros(2) if robot_velocity is None else _as_xy(robot_velocity, "robot_velocity")
            robot = (_as_xy(robot_xy, "robot_xy"), rv)
        h = self._params.time_step_s
        n = max(1, math.ceil(dt / h - _SUBSTEP_SLACK))
        t0 = self._time
        times = [t0]
        rows = [self._pos.copy()]
        elapsed = 0.0
        for i in range(n):
            width = h if i < n - 1 else dt - (n - 1) * h
            if abs(width - h) <= _SUBSTEP_SLACK * h:
                width = h
            robot_now = None if robot is None else (robot[0] + elapsed * robot[1], robot[1])
            extra = self._substep(width, robot_now)
            for offset, positions in extra:
                times.append(t0 + elapsed + offset)
                rows.append(positions)
            elapsed = dt if i == n - 1 else elapsed + width
            times.append(t0 + elapsed)
            rows.append(self._pos.copy())
        self._time = t0 + dt
        return Segment(np.asarray(times), np.stack(rows).reshape(len(rows), len(self), 2))

    def copy(self) -> Crowd:
        """An independent copy that continues exactly as this crowd would."""
        other = Crowd.__new__(Crowd)
        shared = ("_params", "_polygons", "_edge_start", "_edge_vec")  # never changed after construction
        for name, value in self.__dict__.items():
            if name != "_backend":
                other.__dict__[name] = value if name in shared else _copy.deepcopy(value)
        other._backend = None
        other._build_backend()
        return other

    def rollout(self, duration_s: float, dt_s: float) -> Segment:
        """The crowd's future over ``duration_s`` with an invisible robot, from a copy.

        The copy advances in calls of ``dt_s`` (the last one shorter), as an environment stepping
        at ``dt_s`` would advance it; this crowd does not move.

        :return: one segment over the whole duration
        """
        duration, dt = float(duration_s), float(dt_s)
        if not (math.isfinite(duration) and duration > 0 and math.isfinite(dt) and dt > 0):
            raise ValueError("rollout: duration_s and dt_s must be positive finite numbers")
        ahead = self.copy()
        n = max(1, math.ceil(duration / dt - _SUBSTEP_SLACK))
        times = [np.array([ahead.time_s])]
        rows = [ahead._pos.copy()[None]]
        for i in range(n):
            step = dt if i < n - 1 else duration - (n - 1) * dt
            if abs(step - dt) <= _SUBSTEP_SLACK * dt:
                step = dt  # a whole number of steps: the last is a full one, as the environment's
            seg = ahead.advance(step)
            times.append(seg.times_s[1:])
            rows.append(seg.positions_m[1:])
        return Segment(np.concatenate(times), np.concatenate(rows, axis=0))

    # -- models ---------------------------------------------------------------------------------

    def _build_backend(self) -> None:
        model = self._params.model
        if model == "orca":
            self._backend = self._build_rvo2()
        elif model == "social_force":
            self._backend = self._build_social_force()

    def _substep(self, h: float, robot: tuple[np.ndarray, np.ndarray] | None) -> list[tuple[float, np.ndarray]]:
        """Advance by one sub-step of width h; returns any extra (offset, positions) rows inside it."""
        model = self._params.model
        extra: list[tuple[float, np.ndarray]] = []
        if model == "constant_velocity":
            extra = self._step_constant_velocity(h)
        elif model == "orca":
            self._step_orca(h, robot)
        elif model == "social_force":
            self._step_social_force(h, robot)
        self._update_yaw()
        return extra

    def _update_yaw(self) -> None:
        speed = np.linalg.norm(self._vel, axis=1)
        moving = speed > YAW_SPEED_MPS
        self._yaw[moving] = np.arctan2(self._vel[moving, 1], self._vel[moving, 0])

    def _goal_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """Vector to the goal (k, 2) (zero without a goal) and its length (k,) (inf without one)."""
        to_goal = np.where(self._has_goal[:, None], self._goal - self._pos, 0.0)
        dist = np.where(self._has_goal, np.linalg.norm(to_goal, axis=1), np.inf)
        return to_goal, dist

    def _preferred_velocities(self) -> np.ndarray:
        """CrowdNav's preferred velocity: toward the goal, unit length beyond 1 m, shorter within it."""
        to_goal, dist = self._goal_vectors()
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(dist > SLOWDOWN_DISTANCE_M, 1.0 / dist, 1.0 / SLOWDOWN_DISTANCE_M)
        toward = to_goal * scale[:, None] * self._speed[:, None]
        toward[dist <= GOAL_REACHED_M] = 0.0
        return np.where(self._has_goal[:, None], toward, self._free_vel)

    # constant velocity

    def _step_constant_velocity(self, h: float) -> list[tuple[float, np.ndarray]]:
        k = len(self)
        start = self._pos.copy()
        if len(self._edge_start) == 0 or k == 0:
            self._pos = self._pos + self._vel * h
            return []
        a, e = self._edge_start, self._edge_vec
        outward = np.column_stack([e[:, 1], -e[:, 0]])  # each edge's right: the free side
        unit_out = outward / np.linalg.norm(outward, axis=1, keepdims=True)
        remaining = np.full(k, h)
        done = np.zeros(k)  # time of the sub-step used so far
        knots: list[list[tuple[float, np.ndarray]]] = [[] for _ in range(k)]
        active = np.ones(k, dtype=bool)
        for _ in range(MAX_BOUNCES):
            d = self._vel * remaining[:, None]  # (k, 2) the straight move left
            denom = _cross(d[:, None, :], e[None, :, :])  # (k, E)
            ap = a[None, :, :] - self._pos[:, None, :]
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                s = _cross(ap, e[None, :, :]) / denom
                u = _cross(ap, d[:, None, :]) / denom
            entering = (d @ outward.T) < 0
            hit = entering & (denom != 0) & (s >= 0) & (s <= 1) & (u >= 0) & (u <= 1) & active[:, None]
            s = np.where(hit, s, np.inf)
            j = np.argmin(s, axis=1)
            s_hit = s[np.arange(k), j]
            bouncing = np.isfinite(s_hit)
            free = active & ~bouncing
            self._pos[free] += d[free]
            active &= bouncing
            if not np.any(active):
                break
            idx = np.nonzero(active)[0]
            length = np.linalg.norm(d[idx], axis=1)
            s_stop = np.maximum(s_hit[idx] - BOUNCE_BACKOFF_M / length, 0.0)
            self._pos[idx] += d[idx] * s_stop[:, None]
            done[idx] += remaining[idx] * s_hit[idx]
            remaining[idx] *= 1.0 - s_hit[idx]
            n_hat = unit_out[j[idx]]
            vn = np.sum(self._vel[idx] * n_hat, axis=1)
            self._vel[idx] -= 2.0 * vn[:, None] * n_hat
            for i in idx:
                knots[i].append((float(done[i]), self._pos[i].copy()))
        # Persons still bouncing after MAX_BOUNCES stay where they are for the rest of the step.
        bounce_times = sorted({t for person in knots for t, _ in person if 0.0 < t < h})
        if not bounce_times:
            return []
        end = self._pos
        extra = []
        for t in bounce_times:
            row = np.empty((k, 2))
            for i in range(k):
                ts = [0.0] + [tk for tk, _ in knots[i]] + [h]
                ps = [start[i]] + [pk for _, pk in knots[i]] + [end[i]]
                tt = np.asarray(ts)
                pp = np.asarray(ps)
                row[i, 0] = np.interp(t, tt, pp[:, 0])
                row[i, 1] = np.interp(t, tt, pp[:, 1])
            extra.append((t, row))
        return extra

    # ORCA

    def _build_rvo2(self) -> Any:
        import rvo2  # a compiled extension; imported here so this module loads without it

        p = self._params
        margin = RVO2_RADIUS_MARGIN_M
        sim = rvo2.PyRVOSimulator(
            p.time_step_s,
            p.neighbor_dist_m,
            p.max_neighbors,
            p.time_horizon_s,
            p.time_horizon_obst_s,
            p.person_radius_m + margin,
            p.preferred_speed_mps,
        )
        for i in range(len(self)):
            sim.addAgent(
                (float(self._pos[i, 0]), float(self._pos[i, 1])),
                p.neighbor_dist_m,
                p.max_neighbors,
                p.time_horizon_s,
                p.time_horizon_obst_s,
                p.person_radius_m + margin,
                float(self._speed[i]),
                (float(self._vel[i, 0]), float(self._vel[i, 1])),
            )
        if p.robot_visible:
            sim.addAgent(
                ROBOT_PARKING_XY,
                p.neighbor_dist_m,
                p.max_neighbors,
                p.time_horizon_s,
                p.time_horizon_obst_s,
                p.robot_radius_m + margin,
                p.preferred_speed_mps,
                (0.0, 0.0),
            )
        for poly in self._polygons:
            sim.addObstacle([(float(x), float(y)) for x, y in poly])
        if self._polygons:
            sim.processObstacles()
        return sim

    def _step_orca(self, h: float, robot: tuple[np.ndarray, np.ndarray] | None) -> None:
        sim = self._backend
        k = len(self)
        if k == 0:
            return  # the robot alone: nothing to move
        pref = self._preferred_velocities()
        angles = self._rng.uniform(0.0, 2.0 * math.pi, size=k)  # drawn every sub-step: one stream
        noise = self._params.symmetry_noise
        if noise > 0:
            moving = np.any(pref != 0.0, axis=1)
            jitter = noise * self._speed[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
            pref = pref + np.where(moving[:, None], jitter, 0.0)
        sim.setTimeStep(float(h))
        # The state lives in numpy; RVO2 gets it anew each sub-step, so a rebuilt copy is identical.
        for i in range(k):
            sim.setAgentPosition(i, (float(self._pos[i, 0]), float(self._pos[i, 1])))
            sim.setAgentVelocity(i, (float(self._vel[i, 0]), float(self._vel[i, 1])))
            sim.setAgentPrefVelocity(i, (float(pref[i, 0]), float(pref[i, 1])))
        if self._params.robot_visible:
            if robot is None:
                xy, v = ROBOT_PARKING_XY, (0.0, 0.0)
            else:
                xy = (float(robot[0][0]), float(robot[0][1]))
                v = (float(robot[1][0]), float(robot[1][1]))
            sim.setAgentPosition(k, xy)
            sim.setAgentVelocity(k, v)
            sim.setAgentPrefVelocity(k, v)
        sim.doStep()
        self._pos = np.array([sim.getAgentPosition(i) for i in range(k)], dtype=np.float64)
        self._vel = np.array([sim.getAgentVelocity(i) for i in range(k)], dtype=np.float64)

    # social force

    def _build_social_force(self) -> Any:
        sim = social_force_simulator(np.zeros((0, 6)), self._polygons)
        for force in sim.forces:
            if type(force).__name__ == "DesiredForce":
                force.config.config["relaxation_time"] = float(self._params.relaxation_time_s)
        sim.peds.agent_radius = float(self._params.person_radius_m)
        return sim

    def _step_social_force(self, h: float, robot: tuple[np.ndarray, np.ndarray] | None) -> None:
        k = len(self)
        if k == 0:
            return
        sim = self._backend
        to_goal, dist = self._goal_vectors()
        arrived = self._has_goal & (dist <= GOAL_REACHED_M)
        with np.errstate(invalid="ignore", divide="ignore"):
            beyond = self._goal + SF_LIBRARY_STOP_M * to_goal / dist[:, None]
        lib_goal = np.where(self._has_goal[:, None], np.where(arrived[:, None], self._pos, beyond), self._far_goal)
        speed = np.where(self._has_goal, self._speed * np.minimum(1.0, dist / SLOWDOWN_DISTANCE_M), self._speed)
        speed[arrived] = 0.0
        rows = np.column_stack([self._pos, self._vel, lib_goal])
        if robot is not None:
            rxy, rv = robot
            rows = np.vstack([rows, np.concatenate([rxy, rv, rxy + FAR_GOAL_M * rv])])
            speed = np.append(speed, np.linalg.norm(rv))
        peds = sim.peds
        peds.state = rows
        peds.max_speeds = speed.copy()  # desired speed and speed cap (library: 1.3 x initial speed)
        peds.initial_speeds = speed / peds.max_speed_multiplier
        peds.step_width = float(h)
        with np.errstate(invalid="ignore", divide="ignore"):
            sim.step_once()
        new = peds.state
        self._pos = new[:k, 0:2].copy()
        self._vel = new[:k, 2:4].copy()
        # The library keeps every state it ever had; only the current one is needed.
        del peds.ped_states[:-1]
        del peds.group_states[:-1]


def make_crowd(
    persons: Any,
    goals: Any,
    params: CrowdParams,
    obstacles: Sequence[Any] | CrowdObstacles = (),
    seed: int = 0,
) -> Crowd:
    """Build a crowd.

    :param persons: shape (k, 5): x (m), y (m), yaw (rad), vx (m/s), vy (m/s), world frame
    :param goals: shape (k, 2) (m), a NaN row for a person without a goal; None: no goals
    :param params: the motion model and its constants
    :param obstacles: polygons, each an (m, 2) vertex array (m >= 2), closed implicitly, the
        blocked side on each edge's left; or them prepared by :func:`prepare_obstacles`
    :param seed: seed of ORCA's symmetry-breaking noise
    """
    return Crowd(persons, goals, params, obstacles, seed)
