"""The RLSLM navigation task as a Gymnasium environment (docs/design.md sections 1-3).

Usage::

    import gymnasium
    import rlslm_ros.envs  # registers rlslm/SocialNav-v0
    env = gymnasium.make("rlslm/SocialNav-v0", scenario=my_scenario)

The per-step discomfort is the compiled :func:`rlslm_ros.core.slm.point_discomfort` (numpy
calls on tiny arrays cost microseconds each, more than the whole formula); collisions with the
map are the compiled swept-disc test :func:`rlslm_ros.core.world.segment_free`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from rlslm_ros.core.features import SIGMA_MAX, GeneralistObservation, SigmaDistribution, StaticGeneralistObservation
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.people.motion import Crowd, CrowdObstacles, make_crowd, min_distance_during, prepare_obstacles
from rlslm_ros.core.render import SceneRaster
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.core.slm import kernel_array, point_discomfort
from rlslm_ros.core.world import GeodesicField, MapError, segment_free

__all__ = [
    "ENV_ID",
    "SocialNavEnv",
    "ObsMode",
    "OBS_MODES",
    "register_obs_mode",
    "register_env",
    "FastDiscomfort",
    "REASON_GOAL",
    "REASON_COLLISION_MAP",
    "REASON_COLLISION_PERSON",
    "REASON_STEP_LIMIT",
]

ENV_ID = "rlslm/SocialNav-v0"
REASON_GOAL = "goal"
REASON_COLLISION_MAP = "collision_map"
REASON_COLLISION_PERSON = "collision_person"
REASON_STEP_LIMIT = "step_limit"
# Without a map, the paper layout's position bounds extend this far around the scene (m).
FREE_SPACE_BOUNDS_M = 1.0e4

# Observation dtype; SB3 policies run in float32.
OBS_DTYPE = np.float32
# Headroom of the observation bounds beyond the exact extremes, so float32 rounding of a
# value lying on a bound can never fall outside the declared space.
BOUND_MARGIN_M = 0.01
# Pixel size (m) of rgb_array frames: 15 m rooms render at 375 x 375 px.
RENDER_RESOLUTION_M = 0.04

ScenarioSource = Scenario | Sequence[Scenario] | Callable[[np.random.Generator], Scenario]


class FastDiscomfort:
    """R_s of one agent pose for a fixed set of persons, without per-call numpy overhead.

    The compiled :func:`rlslm_ros.core.slm.point_discomfort`, bound to the persons and constants.

    :param persons: shape (k, 3): x (m), y (m), yaw (rad)
    :param params: SLM constants
    """

    def __init__(self, persons: np.ndarray, params: SLMParams) -> None:
        self.persons = np.ascontiguousarray(np.asarray(persons, dtype=np.float64).reshape(-1, 3))
        self.params = params
        self._consts = kernel_array(params)

    def __call__(self, x_m: float, y_m: float, yaw_rad: float) -> float:
        """Summed F' at agent position (x_m, y_m) (m) with heading ``yaw_rad`` (rad)."""
        return float(point_discomfort(x_m, y_m, math.cos(yaw_rad), math.sin(yaw_rad), self.persons, self._consts))


@dataclass(frozen=True)
class ObsMode:
    """An observation layout: its space, how to build one observation, and what actions mean.

    :param space: ``space(env) -> gymnasium.spaces.Box``, called once in ``__init__``
    :param build: ``build(env) -> np.ndarray`` of the current state, called every step
    :param description: one line for docs and errors
    :param observation: ``observation(env)``, the builder of a generalist layout (whose
        ``n_actions``, ``motion`` and ``action_of`` define the actions); None: action k is a full
        step along absolute heading k
    :param fixed_person_count: whether the space depends on the number of persons, so that
        every scenario of one environment must have the same count
    :param moving_persons: whether persons may move (else the scenario's persons stand still)
    """

    space: Callable[[SocialNavEnv], spaces.Box]
    build: Callable[[SocialNavEnv], np.ndarray]
    description: str = ""
    observation: Callable[[SocialNavEnv], Any] | None = None
    fixed_person_count: bool = True
    moving_persons: bool = False


def _paper_space(env: SocialNavEnv) -> spaces.Box:
    # The agent may stand up to one step outside the room's bounds on the terminal step.
    xmin, ymin, xmax, ymax = env.bounds_m
    reach = env.task.step_length_m + BOUND_MARGIN_M
    span = max(xmax - xmin, ymax - ymin) + reach
    per_low = [-span, -span, -math.pi]
    per_high = [span, span, math.pi]
    low = np.array([xmin - reach, ymin - reach] + per_low * env.n_persons, dtype=OBS_DTYPE)
    high = np.array([xmax + reach, ymax + reach] + per_high * env.n_persons, dtype=OBS_DTYPE)
    return spaces.Box(low=low, high=high, dtype=OBS_DTYPE)


def _paper_build(env: SocialNavEnv) -> np.ndarray:
    ax, ay = env._x_m, env._y_m
    values = [ax, ay]
    for px, py, yaw in env._person_rows:
        values += (px - ax, py - ay, yaw)
    return np.array(values, dtype=OBS_DTYPE)


def _layout(kind: type) -> Callable[[SocialNavEnv], Any]:
    def observation(env: SocialNavEnv) -> Any:
        # Built per environment so that the probes use its task and SLM variant (ablations).
        cached = getattr(env, "_observation", None)
        if cached is None or type(cached) is not kind:
            env._observation = kind(task=env.task, params=env.slm_params)
        return env._observation

    return observation


def _layout_build(env: SocialNavEnv, geodesic: GeodesicField | None = None) -> np.ndarray:
    return env._mode.observation(env).build(env.agent_xy, env.goal_xy, env.persons_state, env.sigma,
                                            env.scenario.static_map, env.geodesic if geodesic is None else geodesic,
                                            env.task.step_time_s)


def _goal_space(env: SocialNavEnv) -> spaces.Box:
    return spaces.Box(low=-np.inf, high=np.inf, shape=(4,), dtype=OBS_DTYPE)


def _goal_build(env: SocialNavEnv) -> np.ndarray:
    return np.array([env._x_m, env._y_m, env._gx_m, env._gy_m], dtype=OBS_DTYPE)


_GENERALIST = _layout(GeneralistObservation)
_STATIC_GENERALIST = _layout(StaticGeneralistObservation)

OBS_MODES: dict[str, ObsMode] = {
    "paper": ObsMode(
        _paper_space,
        _paper_build,
        "s in R^(3n+2): agent (x, y) (m), then per person (x_rel, y_rel) (m) and yaw (rad, in [-pi, pi])",
    ),
    "generalist": ObsMode(
        lambda env: _GENERALIST(env).space(),
        _layout_build,
        "maps, walking persons, 41 actions (full and half steps, stay) relative to the geodesic descent "
        "(rlslm_ros.core.features.GeneralistObservation)",
        observation=_GENERALIST,
        fixed_person_count=False,
        moving_persons=True,
    ),
    "generalist-v2": ObsMode(
        lambda env: _STATIC_GENERALIST(env).space(),
        _layout_build,
        "the first generalists' layout: goal-aligned SLM probes per heading, static persons, 20 actions "
        "(rlslm_ros.core.features.StaticGeneralistObservation)",
        observation=_STATIC_GENERALIST,
        fixed_person_count=False,
        moving_persons=True,  # the persons walk; this layout only does not see their velocities
    ),
    "goal": ObsMode(
        _goal_space,
        _goal_build,
        "agent (x, y) and goal (x, y) (m), any person count: for policies that read the environment's state "
        "(planners' path followers, the lookahead)",
        fixed_person_count=False,
        moving_persons=True,
    ),
}


def register_obs_mode(name: str, mode: ObsMode) -> None:
    """Add an observation mode, selectable as ``SocialNavEnv(obs_mode=name)``.

    :raises ValueError: when ``name`` is already taken
    """
    if name in OBS_MODES:
        raise ValueError(f"observation mode {name!r} is already registered")
    OBS_MODES[name] = mode


def _wrap_angle_rad(angle: float) -> float:
    """Angle wrapped to [-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


class SocialNavEnv(gymnasium.Env):
    """Socially-aware navigation among persons, in free space or in a mapped building (the RLSLM task).

    ## Description
    An agent walks from a start to a goal among persons, in unbounded free space or on a static
    map (the paper's 15 m room is one: four walls). Each step it moves along one of
    ``n_headings`` directions: exactly ``step_length_m`` (0.45 m), or, in the generalist mode,
    half of it or not at all (the stay). Every step takes ``task.step_time_s`` seconds, during
    which walking persons move under the scenario's crowd model. The agent is rewarded for
    progress along the geodesic distance to the goal, charged for energy, and penalised by the
    Social Locomotion Model discomfort it causes (docs/design.md sections 1-3).

    ## Action Space
    ``obs_mode="paper"`` (and ``goal``): ``Discrete(n_headings)`` (20): action k moves
    ``step_length_m`` along yaw 2*pi*k/n_headings (rad, CCW from +x). ``obs_mode="generalist"``:
    ``Discrete(2 n_headings + 1)`` (41): j < n a full step along the j-th heading counted from the
    one nearest the direction in which the geodesic distance falls fastest, n + j a half step
    along it, 2n the stay. ``generalist-v2``: the first generalists' 20 relative headings.
    ``info["heading_index"]`` gives the absolute heading taken (None for a stay).

    ## Observation Space
    ``obs_mode="paper"``: a float32 ``Box`` of shape (3n + 2,) for n persons: the agent
    position (x, y) in metres in the scenario frame, then for each person its position
    relative to the agent (x_p - x, y_p - y) in metres and its yaw in radians, wrapped to
    [-pi, pi]. Bounds cover the scene's map plus one step.

    ``obs_mode="generalist"``: :class:`rlslm_ros.core.features.GeneralistObservation` (float32,
    195 values): per heading the geodesic progress, the SLM discomfort at four probes against
    the persons predicted to the time the robot gets there, the free distance against the map,
    and the person clearance of a full and a half step; the stay's clearance, the goal distance,
    sigma, two angles, and the six nearest persons' position and velocity. It accepts any number
    of persons and any map, and is invariant to where the scene sits. ``generalist-v2``: the
    first generalists' layout (:class:`~rlslm_ros.core.features.StaticGeneralistObservation`,
    203 values). With ``sigma_range`` set, each reset draws sigma from it, so one policy learns
    the whole comfort-efficiency trade-off with sigma as an input. Other modes can be added with
    :func:`register_obs_mode`.

    ## Rewards
    A non-terminal step earns ``(D_{t-1} - D_t)/l - alpha - sigma * R_s(s_t)``: progress along the
    geodesic distance D to the goal (the straight line in free space), energy (alpha per step,
    the stay included), and social discomfort R_s with the agent's heading equal to the yaw of the
    last move and the persons where they are at the end of the step. A terminal step earns
    exactly +C (goal) or -C (a collision, or the step limit). ``info`` carries the terms
    ``progress``, ``energy``, ``social``, ``terminal`` (their sum is the reward), plus
    ``discomfort`` (R_s), ``distance_to_goal_m``, ``reason`` and ``is_success``.

    ## Starting State
    The agent stands at the scenario's start, heading toward the goal. When several
    scenarios are given, ``reset`` draws one with the environment's seeded generator.

    ## Episode End
    - Terminated, +C: the goal is closer than one step (straight line, D_t < l); ``reason="goal"``.
    - Terminated, -C: the robot's disc (``task.robot_radius_m``) touched a blocked cell of the map
      during the step; ``reason="collision_map"``.
    - Terminated, -C (not in the paper mode): the robot came closer to a person than
      ``task.collision_distance_m`` at any moment of the step; ``reason="collision_person"``.
    - Truncated, -C: ``task.max_steps`` steps taken; ``reason="step_limit"``.

    ## Arguments
    :param scenario: a :class:`Scenario`; or a sequence of them, or a callable
        ``f(np_random) -> Scenario``, to draw one at each reset. In the paper mode all must
        have the same number of persons and fit the first scenario's bounds.
        None (the default, so that ``gymnasium.make("rlslm/SocialNav-v0")`` works) is the
        bundled default scene, ``config/scenarios/default.yaml``.
    :param sigma: weight of the social term (default ``task.sigma``, the paper's 0.5)
    :param slm_params: SLM constants, e.g. ``SLMParams.variant("wo_hrsc")`` for ablations
    :param task: task constants (step length and time, headings, alpha, C, step limit, radii)
    :param obs_mode: a key of :data:`OBS_MODES` (default ``"paper"``)
    :param render_mode: ``None`` or ``"rgb_array"`` (a numpy frame, :mod:`rlslm_ros.core.render`)
    :param sigma_range: ``(low, high)``: draw sigma uniformly at each reset; or a
        :class:`~rlslm_ros.core.features.SigmaDistribution` to draw from (None: keep ``sigma``);
        ``options={"sigma": s}`` at reset forces one value
    :param person_collisions: end an episode when the robot touches a person (default: in every
        mode but the paper's, whose persons only cause discomfort)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: ScenarioSource | None = None,
        sigma: float | None = None,
        slm_params: SLMParams = SLMParams(),
        task: TaskParams = TaskParams(),
        obs_mode: str = "paper",
        render_mode: str | None = None,
        sigma_range: tuple[float, float] | SigmaDistribution | None = None,
        person_collisions: bool | None = None,
    ) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; expected one of {sorted(OBS_MODES)}")
        self.task = task
        self.slm_params = slm_params
        self.sigma = float(task.sigma if sigma is None else sigma)
        if not math.isfinite(self.sigma) or self.sigma < 0:
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
        distribution = sigma_range
        if sigma_range is not None and not isinstance(sigma_range, SigmaDistribution):
            lo, hi = (float(v) for v in sigma_range)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(f"sigma_range must be (low, high) with 0 <= low <= high, got {sigma_range!r}")
            distribution = SigmaDistribution.uniform(lo, hi)
        if distribution is not None and obs_mode.startswith("generalist") and distribution.high > SIGMA_MAX:
            raise ValueError(f"the generalist observation encodes sigma up to {SIGMA_MAX}, got {sigma_range!r}")
        self.sigma_distribution: SigmaDistribution | None = distribution
        self.sigma_range = (distribution.low, distribution.high) if distribution is not None else None
        self.obs_mode = obs_mode
        self.render_mode = render_mode
        self.person_collisions = obs_mode != "paper" if person_collisions is None else bool(person_collisions)
        self._scenarios: tuple[Scenario, ...] = ()
        self._sampler: Callable[[np.random.Generator], Scenario] | None = None
        if scenario is None:
            from rlslm_ros.core.resources import default_scenario_path
            from rlslm_ros.core.scenario import load_scenario

            scenario = load_scenario(default_scenario_path(), task=task)
        if isinstance(scenario, Scenario):
            self._scenarios = (scenario,)
        elif callable(scenario):
            self._sampler = scenario
        else:
            self._scenarios = tuple(scenario)
            if not self._scenarios or not all(isinstance(s, Scenario) for s in self._scenarios):
                raise ValueError("scenario must be a Scenario, a non-empty sequence of Scenarios, or a callable")
        first = self._scenarios[0] if self._scenarios else self._sampler(np.random.default_rng(0))  # type: ignore[misc]
        self.n_persons = len(first.persons)
        self._mode = OBS_MODES[obs_mode]
        self.bounds_m = self._declared_bounds(first)
        for sc in self._scenarios:
            self._check_compatible(sc)
        layout = self._mode.observation(self) if self._mode.observation is not None else None
        self.action_space = spaces.Discrete(layout.n_actions if layout is not None else task.n_headings)
        self._heading_unit = [
            (math.cos(task.heading_yaw_rad(k)), math.sin(task.heading_yaw_rad(k))) for k in range(task.n_headings)
        ]
        self._load(first)
        self.observation_space = self._mode.space(self)
        self._render_cache: SceneRaster | None = None

    # --- public state ---------------------------------------------------------------------

    @property
    def agent_xy(self) -> np.ndarray:
        """Agent position (m), shape (2,)."""
        return np.array([self._x_m, self._y_m])

    @property
    def path(self) -> np.ndarray:
        """Visited positions (m) since reset, shape (steps + 1, 2), starting at the start."""
        return np.array(self._path, dtype=np.float64)

    @property
    def persons_path(self) -> np.ndarray:
        """The persons at every visited position (x, y, yaw, vx, vy), shape (steps + 1, k, 5)."""
        return np.array(self._persons_path, dtype=np.float64).reshape(len(self._persons_path), -1, 5)

    @property
    def time_s(self) -> float:
        """Time since reset (s): steps x the step time."""
        return self.steps * self.task.step_time_s

    @property
    def distance_to_goal_m(self) -> float:
        """D now (m): the geodesic distance to the goal, or the straight line (inf: no way there)."""
        return self._dist_m

    @property
    def persons_move(self) -> bool:
        """Whether the persons walk in this episode (a moving crowd in a mode that moves them)."""
        return self._crowd is not None or self._crowd_recipe is not None

    def _live_crowd(self) -> Crowd | None:
        """The episode's crowd, built at its first use: a node's model environment is reset for
        every decision and mostly never stepped."""
        if self._crowd is None and self._crowd_recipe is not None:
            self._crowd = make_crowd(*self._crowd_recipe)
            self._crowd_recipe = None
        return self._crowd

    def persons_forecast(self, steps: int) -> np.ndarray:
        """The persons' (x, y, yaw) at this and the next ``steps`` step times, shape (steps + 1, k, 3).

        The crowd is advanced on a copy as the environment advances it, without a robot: exact
        while the persons do not see the robot (``crowd.robot_visible`` False, the default). A
        crowd that stands still repeats its current row.
        """
        n = max(0, int(steps))
        now = self.persons_state[:, :3]
        crowd = self._live_crowd()
        if crowd is None:
            return np.repeat(now[None], n + 1, axis=0)
        ahead = crowd.copy()
        rows = [now.copy()]
        for _ in range(n):
            ahead.advance(self.task.step_time_s)
            rows.append(ahead.state()[:, :3])
        return np.stack(rows)

    def fork(self) -> SocialNavEnv:
        """An independent copy of this environment in its current state, which continues exactly as
        this one would (its crowd and random generator copied), e.g. to try moves ahead."""
        other = copy.copy(self)
        other._path = list(self._path)
        other._persons_path = [p.copy() for p in self._persons_path]
        other._crowd = None if self._crowd is None else self._crowd.copy()  # else the same recipe, if any
        other._np_random = copy.deepcopy(self._np_random)
        other._render_cache = None
        return other

    def motion_of_action(self, action: Any, geodesic: GeodesicField | None = None) -> tuple[float, int | None]:
        """(length (m), absolute heading index k, or None for the stay) of ``action`` now, in this
        environment's observation mode (heading k is yaw 2*pi*k/n, docs/design.md section 1).

        :param geodesic: the distance field that sets the actions' reference heading, for an
            observation from :meth:`observe` with it (default: the episode's)
        :raises ValueError: for an action outside the action space
        """
        a = int(action)
        if not 0 <= a < int(self.action_space.n):
            raise ValueError(f"action must be in [0, {int(self.action_space.n)}), got {action!r}")
        if self._mode.observation is None:
            return self.task.step_length_m, a
        field = self.geodesic if geodesic is None else geodesic
        return self._mode.observation(self).motion(a, self.agent_xy, self.goal_xy, field)

    def observe(self, geodesic: GeodesicField | None = None) -> np.ndarray:
        """The observation of the current state, as :meth:`step` returns it; with ``geodesic``,
        built with that distance field to the goal instead of the episode's (its progress
        features and reference heading follow it; :meth:`motion_of_action` reads its actions).

        :raises ValueError: with ``geodesic`` in an observation mode without a distance field
        """
        if geodesic is None:
            return self._mode.build(self)
        if self._mode.observation is None:
            raise ValueError(f"obs_mode {self.obs_mode!r} has no distance field to replace")
        return _layout_build(self, geodesic)

    def heading_of_action(self, action: Any) -> int | None:
        """The absolute heading index that ``action`` moves along now (None for the stay)."""
        return self.motion_of_action(action)[1]

    def action_of_heading(self, heading: int | None, length_m: float | None = None) -> int:
        """The action that moves ``length_m`` (default: a full step) along absolute heading index
        ``heading`` now; ``heading`` None is the stay (inverse of :meth:`motion_of_action`)."""
        length = self.task.step_length_m if length_m is None else float(length_m)
        if self._mode.observation is None:
            if heading is None or length <= 0:
                raise ValueError(f"obs_mode {self.obs_mode!r} has no stay")
            return int(heading) % self.task.n_headings
        k = None if heading is None else int(heading) % self.task.n_headings
        return self._mode.observation(self).action_of(length, k, self.agent_xy, self.goal_xy, self.geodesic)

    # --- gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; ``options={"scenario": Scenario}`` forces a scenario."""
        super().reset(seed=seed)
        forced = (options or {}).get("scenario")
        if forced is not None:
            scenario = forced
        elif self._sampler is not None:
            scenario = self._sampler(self.np_random)
        elif len(self._scenarios) == 1:
            scenario = self._scenarios[0]
        else:
            scenario = self._scenarios[int(self.np_random.integers(len(self._scenarios)))]
        self._check_compatible(scenario)
        forced_sigma = (options or {}).get("sigma")
        if forced_sigma is not None:
            if not math.isfinite(float(forced_sigma)) or float(forced_sigma) < 0:
                raise ValueError(f"sigma must be a finite number >= 0, got {forced_sigma!r}")
            self.sigma = float(forced_sigma)
        elif self.sigma_distribution is not None:
            self.sigma = self.sigma_distribution.sample(self.np_random)
        self._load(scenario)
        return self._mode.build(self), self._info(0.0, 0.0, 0.0, 0.0, None)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Move (or stay) as ``action`` says for one step time; see the class docstring for the reward."""
        length, k = self.motion_of_action(action)
        self.heading_index = k
        x0, y0 = self._x_m, self._y_m
        if k is not None and length > 0:
            ux, uy = self._heading_unit[k]
            self._x_m += length * ux
            self._y_m += length * uy
            self.agent_yaw = self.task.heading_yaw_rad(k)
        self.steps += 1
        self._path.append((self._x_m, self._y_m))
        hit_person = self._move_persons(x0, y0)
        d_prev = self._dist_m
        self._dist_m = self._distance(self._x_m, self._y_m)
        self._discomfort = self._rs(self._x_m, self._y_m, self.agent_yaw)
        l_m = self.task.step_length_m
        c = self.task.terminal_reward
        terminated = truncated = False
        reason = None
        progress = energy = social = terminal = 0.0
        if self._map_tables is not None and not segment_free(x0, y0, self._x_m, self._y_m, self.task.robot_radius_m,
                                                             *self._map_tables):
            terminated, reason, terminal = True, REASON_COLLISION_MAP, -c
        elif hit_person:
            terminated, reason, terminal = True, REASON_COLLISION_PERSON, -c
        elif math.hypot(self._gx_m - self._x_m, self._gy_m - self._y_m) < l_m:
            terminated, reason, terminal = True, REASON_GOAL, c
        elif self.steps >= self.task.max_steps:
            truncated, reason, terminal = True, REASON_STEP_LIMIT, -c
        else:
            progress = (d_prev - self._dist_m) / l_m
            energy = -self.task.alpha
            social = -self.sigma * self._discomfort
        reward = progress + energy + social + terminal
        return (self._mode.build(self), reward, terminated, truncated,
                self._info(progress, energy, social, terminal, reason))

    def render(self) -> np.ndarray | None:
        """An RGB frame (h, w, 3) of the scene, comfort field and path; None without render_mode."""
        if self.render_mode != "rgb_array":
            return None
        if self._render_cache is None or self._render_cache.scenario is not self.scenario:
            self._render_cache = SceneRaster(self.scenario, RENDER_RESOLUTION_M, self.slm_params)
        return self._render_cache.frame(self.path)

    # --- internals ------------------------------------------------------------------------

    def _declared_bounds(self, scenario: Scenario) -> tuple[float, float, float, float]:
        if scenario.static_map is not None:
            return scenario.static_map.bounds()
        if self._mode.fixed_person_count:  # the paper layout needs bounded positions
            cx, cy = scenario.start
            return (cx - FREE_SPACE_BOUNDS_M, cy - FREE_SPACE_BOUNDS_M, cx + FREE_SPACE_BOUNDS_M,
                    cy + FREE_SPACE_BOUNDS_M)
        return scenario.bounds()

    def _check_compatible(self, scenario: Scenario) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"expected a Scenario, got {type(scenario).__name__}")
        if self._mode.fixed_person_count and len(scenario.persons) != self.n_persons:
            raise ValueError(
                f"scenario {scenario.name!r} has {len(scenario.persons)} persons; this environment's "
                f"observation space was declared for {self.n_persons}"
            )
        if self._mode.fixed_person_count and scenario.static_map is not None:
            xmin, ymin, xmax, ymax = scenario.static_map.bounds()
            bx0, by0, bx1, by1 = self.bounds_m
            if xmin < bx0 - 1e-9 or ymin < by0 - 1e-9 or xmax > bx1 + 1e-9 or ymax > by1 + 1e-9:
                raise ValueError(f"scenario {scenario.name!r} reaches beyond the bounds this environment's "
                                 f"observation space was declared for ({[round(v, 3) for v in self.bounds_m]})")

    def _crowd_obstacles(self, world: Any) -> CrowdObstacles | tuple[()]:
        """The map's outlines prepared for a crowd, once per map (the nodes reset per decision)."""
        if world is None:
            return ()
        cached = getattr(self, "_prepared_obstacles", None)
        if cached is None or cached[0] is not world:
            cached = (world, prepare_obstacles(world.obstacle_polygons()))
            self._prepared_obstacles = cached
        return cached[1]

    def _load(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._x_m, self._y_m = float(scenario.start[0]), float(scenario.start[1])
        self._gx_m, self._gy_m = float(scenario.goal[0]), float(scenario.goal[1])
        self.agent_yaw = math.atan2(self._gy_m - self._y_m, self._gx_m - self._x_m)
        self.steps = 0
        self._path = [(self._x_m, self._y_m)]
        world = scenario.static_map
        self._map_tables = None if world is None else world.kernel_tables()
        try:
            self.geodesic = scenario.geodesic(self.task)
        except MapError as exc:
            raise ValueError(f"scenario {scenario.name!r}: {exc}") from None
        # the straight line, unless walls make the geodesic distance differ
        self._straight = self.geodesic.grid is None
        self._dist_m = self._distance(self._x_m, self._y_m)
        self.goal_xy = np.array([self._gx_m, self._gy_m])
        self.heading_index: int | None = None
        self._crowd: Crowd | None = None
        self._crowd_recipe: tuple[Any, ...] | None = None  # make_crowd's arguments until first used
        state = np.zeros((len(scenario.persons), 5))
        if scenario.persons:
            state[:, :3] = scenario.persons_array()
            if self._mode.moving_persons and scenario.crowd.model != "static":
                state[:, 3:5] = scenario.velocities_array()
                goals = scenario.person_goals_array()
                # a new crowd's state is its given one (make_crowd copies it)
                self._crowd_recipe = (state.copy(), goals, scenario.crowd, self._crowd_obstacles(world),
                                      int(self.np_random.integers(2**31)))
        self._set_persons(state)
        self._persons_path = [state.copy()]

    def _set_persons(self, state: np.ndarray) -> None:
        self.persons_state = state
        self.persons_array = np.ascontiguousarray(state[:, :3])
        self._person_rows = [(x, y, _wrap_angle_rad(yaw)) for x, y, yaw in self.persons_array.tolist()]
        self._rs = FastDiscomfort(self.persons_array, self.slm_params)
        self._discomfort = self._rs(self._x_m, self._y_m, self.agent_yaw)

    def _move_persons(self, x0: float, y0: float) -> bool:
        """Advance the crowd over the step; True when the robot touched a person during it."""
        x1, y1 = self._x_m, self._y_m
        crowd = self._live_crowd()
        if crowd is None:
            self._persons_path.append(self.persons_state)
            if not self.person_collisions or not len(self.persons_state):
                return False
            from rlslm_ros.core.features import segment_clearances_m

            gap = segment_clearances_m(np.array([x0, y0]), np.array([[x1 - x0, y1 - y0]]), self.persons_state)
            return bool(gap[0] < self.task.collision_distance_m)
        dt = self.task.step_time_s
        velocity = np.array([(x1 - x0) / dt, (y1 - y0) / dt])
        segment = crowd.advance(dt, robot_xy=np.array([x0, y0]), robot_velocity=velocity)
        self._set_persons(crowd.state())
        self._persons_path.append(self.persons_state.copy())
        if not self.person_collisions:
            return False
        gaps = min_distance_during(np.array([x0, y0]), np.array([x1, y1]), segment)
        return bool(len(gaps) and float(np.min(gaps)) < self.task.collision_distance_m)

    def _distance(self, x: float, y: float) -> float:
        if self._straight:
            return math.hypot(self._gx_m - x, self._gy_m - y)
        return float(self.geodesic.distance_m(np.array([x, y])))

    def _info(self, progress: float, energy: float, social: float, terminal: float, reason: str | None) -> dict:
        return {
            "progress": progress,
            "energy": energy,
            "social": social,
            "terminal": terminal,
            "discomfort": self._discomfort,
            "distance_to_goal_m": self._dist_m,
            "reason": reason,
            "is_success": reason == REASON_GOAL,
            "heading_index": self.heading_index,
            "sigma": self.sigma,
            "time_s": self.time_s,
        }


def register_env() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent; the entry point is a string)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="rlslm_ros.core.env:SocialNavEnv")


register_env()
