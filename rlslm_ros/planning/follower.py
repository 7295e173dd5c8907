"""Acting policies over planners: drive a planned path in the environment with its 20 headings.

:class:`PathFollowerPolicy` is a :class:`rlslm_ros.core.policy.Policy`, so the benchmark and
``rlslm-rollout`` run a baseline exactly like a trained policy. It does not read the observation
(whose layout depends on the environment's mode); it binds to the environment instance and reads
``env.unwrapped.agent_xy`` and ``env.unwrapped.scenario``, and it turns the heading it wants into
the environment's action with ``action_of_heading``, so it works under any observation mode.
:class:`OraclePolicy` replays the oracle's own lattice actions, so its episode is the plan.

Tracking is pure pursuit with a lookahead of one step: the agent's position is projected onto
the path, never moving backwards along it, and the action is the heading closest to the
direction from the agent to the point one step length further along the path (or to the path's
end). A lattice agent strays a few centimetres from a path it follows; where the path hugs a
wall, the heading closest to that direction could touch the wall and end the episode, so the
follower takes the closest heading whose step keeps the robot's disc off the map instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.paths import as_path
from rlslm_ros.core.policy import Policy
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.core.world import StaticMap

__all__ = ["PathFollowerPolicy", "OraclePolicy", "heading_action"]

Planner = Callable[..., np.ndarray]
# How far ahead of the current progress (in step lengths) the projection may jump.
PROJECTION_WINDOW_STEPS = 3.0
# The oracle forecasts walking persons at least this many steps ahead ...
MIN_FORECAST_STEPS = 40
# ... and keeps this much farther from them than the collision distance (m).
WALKING_MARGIN_M = 0.15


def heading_action(yaw_rad: float, n_headings: int) -> int:
    """The discrete action whose yaw 2*pi*k/n is closest to ``yaw_rad``.

    :param yaw_rad: desired heading (rad)
    :param n_headings: number of headings n
    """
    return int(round(yaw_rad / (2.0 * math.pi / n_headings))) % n_headings


class PathFollowerPolicy(Policy):
    """A fixed path, or a planner re-run for each new scenario, as an acting policy.

    :param path_or_planner: a path (array (n, 2), metres), or a planner
        ``planner(scenario, task=..., **planner_kwargs) -> path`` (:mod:`rlslm_ros.methods` names
        them: ``get_planner(name)``)
    :param task: step length and headings; None takes the bound environment's ``task``
    :param registered: pass the bound environment's ``sigma`` and ``slm_params`` (as ``sigma``
        and ``params``) to the planner unless ``planner_kwargs`` sets them, so that a planner of
        the environment's objective (the oracle) plans for what the environment pays
    :param planner_kwargs: passed to the planner (e.g. ``sigma`` for the oracle)
    """

    obs_mode = "goal"

    def __init__(self, path_or_planner: Planner | Any, task: TaskParams | None = None,
                 registered: bool = False, **planner_kwargs: Any):
        self._registered = registered
        self._planner: Planner | None = path_or_planner if callable(path_or_planner) else None
        self._fixed_path = None if self._planner is not None else as_path(path_or_planner)
        if self._fixed_path is not None and len(self._fixed_path) < 2:
            raise ValueError("PathFollowerPolicy: a path needs at least two points")
        self._task = task
        self._planner_kwargs = planner_kwargs
        self._env: Any = None
        self._scenario: Scenario | None = None
        self.path: np.ndarray | None = self._fixed_path
        self._arc = None if self.path is None else self._arc_lengths(self.path)
        self._progress_m = 0.0

    @classmethod
    def for_env(cls, env: Any, path_or_planner: Planner | Any, **kwargs: Any) -> PathFollowerPolicy:
        """A follower bound to ``env`` (and planned for its current scenario)."""
        policy = cls(path_or_planner, **kwargs)
        policy.reset(env)
        return policy

    @staticmethod
    def _arc_lengths(path: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])

    @property
    def task(self) -> TaskParams:
        """The task parameters in use (the bound environment's unless given)."""
        if self._task is not None:
            return self._task
        env_task = getattr(getattr(self._env, "unwrapped", self._env), "task", None)
        return env_task if isinstance(env_task, TaskParams) else TaskParams()

    def reset(self, env: Any = None) -> None:
        """Bind to ``env`` (if given), restart at the path's beginning, replan if a planner.

        :param env: the environment (a gymnasium env or wrapper, or any object with the
            attributes ``agent_xy`` and ``scenario``, possibly under ``.unwrapped``)
        """
        if env is not None:
            self._env = env
        self._progress_m = 0.0
        if self._planner is not None and self._env is not None:
            self._plan(self._base_env().scenario)

    def _base_env(self) -> Any:
        if self._env is None:
            raise RuntimeError("PathFollowerPolicy is not bound to an environment; call reset(env) or for_env(env)")
        return getattr(self._env, "unwrapped", self._env)

    def _plan(self, scenario: Scenario) -> None:
        assert self._planner is not None
        kwargs = dict(self._planner_kwargs)
        if self._registered:
            base = getattr(self._env, "unwrapped", self._env)
            for key, attr in (("sigma", "sigma"), ("params", "slm_params")):
                if key not in kwargs and getattr(base, attr, None) is not None:
                    kwargs[key] = getattr(base, attr)
        path = as_path(self._planner(scenario, task=self.task, **kwargs))
        if len(path) < 2:
            path = np.asarray([scenario.start, scenario.goal], dtype=np.float64)  # nothing planned: head for the goal
        self.path = path
        self._arc = self._arc_lengths(path)
        self._scenario = scenario
        self._progress_m = 0.0

    def _project(self, xy: np.ndarray) -> float:
        """Arc length (m) of the closest path point to ``xy``, not behind the current progress."""
        assert self.path is not None and self._arc is not None
        window_end = self._progress_m + PROJECTION_WINDOW_STEPS * self.task.step_length_m
        seg = np.flatnonzero((self._arc[1:] >= self._progress_m) & (self._arc[:-1] <= window_end))
        if seg.size == 0:
            return float(self._arc[-1])
        a, b = self.path[seg], self.path[seg + 1]
        ab = b - a
        denom = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
        t = np.clip(np.sum((xy - a) * ab, axis=1) / denom, 0.0, 1.0)
        dist = np.linalg.norm(a + t[:, None] * ab - xy, axis=1)
        i = int(np.argmin(dist))
        s = self._arc[seg[i]] + t[i] * math.sqrt(denom[i])
        return max(self._progress_m, float(s))

    def _point_at(self, s_m: float) -> np.ndarray:
        assert self.path is not None and self._arc is not None
        s = min(s_m, float(self._arc[-1]))
        return np.array([np.interp(s, self._arc, self.path[:, 0]), np.interp(s, self._arc, self.path[:, 1])])

    def action_for(self, agent_xy: Any, world: StaticMap | None = None, radius_m: float = 0.0) -> int:
        """The heading index toward the point one step ahead along the path from ``agent_xy``.

        :param agent_xy: agent position (m), shape (2,)
        :param world: if given, prefer the closest heading whose step keeps a disc of ``radius_m``
            off this map
        :param radius_m: the robot's radius (m)
        """
        xy = np.asarray(agent_xy, dtype=np.float64).reshape(2)
        self._progress_m = self._project(xy)
        target = self._point_at(self._progress_m + self.task.step_length_m)
        delta = target - xy
        if np.linalg.norm(delta) < 1e-12:  # sitting on the path's end: aim at the end again
            delta = self.path[-1] - self.path[-2]
        task = self.task
        wanted = math.atan2(delta[1], delta[0])
        best = heading_action(wanted, task.n_headings)
        if world is None:
            return best
        yaw = 2.0 * np.pi * np.arange(task.n_headings) / task.n_headings
        nxt = xy + task.step_length_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        free = world.segments_free(np.broadcast_to(xy, nxt.shape), nxt, radius_m)
        if free[best] or not np.any(free):
            return best
        off = np.abs((yaw - wanted + np.pi) % (2.0 * np.pi) - np.pi)
        return int(np.argmin(np.where(free, off, np.inf)))

    def act(self, obs: Any, deterministic: bool = True) -> int:
        """The next action for the bound environment's current agent position (``obs`` is ignored)."""
        env = self._base_env()
        scenario = env.scenario
        if self._planner is not None and scenario is not self._scenario:
            self._plan(scenario)
        elif getattr(env, "steps", None) == 0:
            self._progress_m = 0.0
        heading = self.action_for(env.agent_xy, scenario.static_map, self.task.robot_radius_m)
        to_action = getattr(env, "action_of_heading", None)
        return int(to_action(heading)) if to_action is not None else heading

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """SB3-style: the next action for the bound environment's current agent position.

        :param observation: ignored (the position is read from the environment)
        :param state: returned unchanged (no recurrent state)
        :param episode_start: SB3's episode-start flags; a true flag restarts the tracking. When
            it is an array (a vectorised caller with one environment), the action is returned
            as an array of shape (1,)
        :param deterministic: ignored; the follower is deterministic
        :return: (action, state)
        """
        starts = np.asarray(episode_start) if episode_start is not None else None
        if starts is not None and bool(np.any(starts)):
            self._progress_m = 0.0
        action = self.act(observation)
        if starts is not None and starts.ndim >= 1:
            return np.array([action], dtype=np.int64), state
        return np.int64(action), state


class OraclePolicy(Policy):
    """The SLM-optimal oracle as an acting policy: plan at reset, then replay the plan's moves.

    The plan is for the bound environment's scenario, sigma, task, SLM variant, action set (the
    paper's 20 headings, or the generalist's 41 moves with half steps and the stay) and person
    collisions (:func:`rlslm_ros.planning.oracle.plan_oracle`). Walking persons are planned
    against as the environment will move them (:meth:`SocialNavEnv.persons_forecast`), so in
    static scenes and among persons who do not see the robot the episode is the plan itself.
    Where the persons deviate from the forecast (they see the robot and react), the oracle
    replans from where the robot stands.

    :param bin_m: the oracle's position bins (m); None: its defaults (finer among standing persons)
    :param max_expansions: give up a search after this many expansions (0: never)
    :param replan_tolerance_m: replan when a person is farther than this from the forecast (m)
    :param walking_margin_m: among walking persons, keep this much farther from them than the
        collision distance (m): their motion is known to the plan but not to a policy that learns
        from it, and a demonstration that grazes them teaches grazing (standing persons: the
        oracle's own 5 cm)
    :param fallback_weight: when a search gives up (``max_expansions``), search again with the
        heuristic weighted by this (a path at most that factor worse, found much faster); None: no
        second search
    :param fallback_max_expansions: the second search gives up after this many expansions (0:
        never; None: ``max_expansions``)
    :param forecast_steps: how far ahead the walking persons are forecast, in multiples of the
        steps the distance to the goal needs at least (beyond it they are held where they are;
        never fewer than :data:`MIN_FORECAST_STEPS`)
    """

    obs_mode = "goal"

    def __init__(self, bin_m: float | None = None, max_expansions: int = 0,
                 replan_tolerance_m: float = 1e-6, forecast_steps: float = 3.0,
                 fallback_weight: float | None = None, walking_margin_m: float = WALKING_MARGIN_M,
                 fallback_max_expansions: int | None = None) -> None:
        self.bin_m = bin_m
        self.forecast_steps = float(forecast_steps)
        self.fallback_weight = fallback_weight
        self.walking_margin_m = float(walking_margin_m)
        self.max_expansions = int(max_expansions)
        self.fallback_max_expansions = self.max_expansions if fallback_max_expansions is None \
            else int(fallback_max_expansions)
        self.replan_tolerance_m = float(replan_tolerance_m)
        self.plan: Any = None
        self.info: dict[str, Any] = {}
        self.replans = 0
        self.fallbacks = 0
        self._env: Any = None
        self._track: np.ndarray | None = None
        self._plan_step = 0
        self._gave_up_after = 0  # the cap of the plan's search when it gave up, else 0

    def reset(self, env: Any) -> None:
        """Plan for ``env``'s current episode.

        :raises RuntimeError: when the oracle finds no path within the step limit, or gives up
            after ``max_expansions``
        """
        self._env = getattr(env, "unwrapped", env)
        self.replans = 0
        self.fallbacks = 0
        self._replan()
        if not self.plan.success:
            name = self._env.scenario.name
            if self._gave_up_after:
                raise RuntimeError(f"the oracle gave up after {self._gave_up_after} expansions in scenario {name!r}")
            raise RuntimeError(f"the oracle found no path in scenario {name!r} within the step limit")
        self.info = {"oracle_return": self.plan.return_}

    def _replan(self) -> None:
        import dataclasses

        from rlslm_ros.planning.oracle import COLLISION_MARGIN_M, plan_oracle

        base = self._env
        remaining = max(1, int(base.task.max_steps) - int(base.steps))
        actions = "generalist" if int(base.action_space.n) > int(base.task.n_headings) else "lattice"
        self._track = None
        if base.persons_move:
            needed = math.ceil(float(base.geodesic.distance_m(base.agent_xy)) / base.task.step_length_m)
            self._track = base.persons_forecast(min(remaining, max(MIN_FORECAST_STEPS,
                                                                   math.ceil(self.forecast_steps * needed))))
        def plan(weight: float, cap: int) -> Any:
            result = plan_oracle(
                base.scenario, sigma=base.sigma, task=dataclasses.replace(base.task, max_steps=remaining),
                params=base.slm_params, bin_m=self.bin_m, actions=actions, persons_track=self._track,
                person_collisions=bool(base.person_collisions), start_xy=base.agent_xy if base.steps else None,
                max_expansions=cap, heuristic_weight=weight,
                collision_margin_m=self.walking_margin_m if self._track is not None else COLLISION_MARGIN_M,
            )
            self._gave_up_after = cap if 0 < cap < result.expanded else 0
            return result

        self.plan = plan(1.0, self.max_expansions)
        if not self.plan.success and self._gave_up_after and self.fallback_weight is not None:
            self.plan = plan(float(self.fallback_weight), self.fallback_max_expansions)
            self.fallbacks += 1
        self._plan_step = int(base.steps)

    def _off_forecast(self) -> bool:
        if self._track is None:
            return False
        i = min(int(self._env.steps) - self._plan_step, len(self._track) - 1)
        gap = np.linalg.norm(self._env.persons_state[:, :2] - self._track[i, :, :2], axis=1)
        return bool(gap.size and float(gap.max()) > self.replan_tolerance_m)

    def act(self, obs: Any, deterministic: bool = True) -> int:
        """The plan's next move, as the environment's action."""
        if self.plan is None:
            raise RuntimeError("OraclePolicy has no plan; run it with run_episode")
        if self._off_forecast():
            self.replans += 1
            self._replan()
        n = len(self.plan.actions)
        if n == 0:  # no plan from here (boxed in): stay if the action set can, else head for the goal
            return self._fallback()
        i = min(int(self._env.steps) - self._plan_step, n - 1)
        heading = int(self.plan.actions[i])
        length = float(self.plan.lengths[i]) if self.plan.lengths is not None else None
        return int(self._env.action_of_heading(None if heading < 0 else heading, length))

    def _fallback(self) -> int:
        base = self._env
        if int(base.action_space.n) > int(base.task.n_headings):
            return int(base.action_of_heading(None, 0.0))
        delta = base.goal_xy - base.agent_xy
        return int(base.action_of_heading(heading_action(math.atan2(delta[1], delta[0]), base.task.n_headings)))
