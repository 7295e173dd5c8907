"""The acting-policy interface, and the adapter the ROS nodes call (ROS-free).

Every method that drives the environment step by step is a :class:`Policy`: the generalist
(:mod:`rlslm_ros.core.generalist`), a per-scenario Stable-Baselines3 model (:class:`SB3Policy`),
the greedy lookahead (:mod:`rlslm_ros.core.lookahead`) and the path followers over the classic
planners (:mod:`rlslm_ros.planning.follower`). :func:`rlslm_ros.core.episode.run_episode` is the
one loop that runs them.

The nodes do not hold an environment: they know the robot, the goal and the persons.
:class:`StepPolicy` turns that state into a *model environment* (a :class:`SocialNavEnv` whose
scenario starts at the robot) and asks the acting policy for its first step
(:meth:`StepPolicy.next_yaw`), or rolls it forward into the predicted path
(:meth:`StepPolicy.predicted_path`, one :func:`run_episode`). Each thread gets its own model
environment and its own shallow copy of the policy, because ``policy_node`` plans its
``social_plan`` in a worker thread while the executor decides step goals; steps and plans have
separate ones, so that a policy with memory (the generalist remembers the places it has
visited on the way to a goal) carries it from step to step while plans start afresh.
"""

from __future__ import annotations

import copy
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from rlslm_ros.core.model_files import ModelFileError, load_sb3_model
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.paths import smooth_path
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.scenario import Person, Scenario
from rlslm_ros.core.world import Obstacle, StaticMap

__all__ = ["Policy", "SB3Policy", "StepPolicy"]

class Policy:
    """An acting policy: the next action of an environment from its observation.

    :func:`rlslm_ros.core.episode.run_episode` calls :meth:`reset` once the environment has been
    reset (a policy that reads the environment's state binds to it there; a learned one checks
    that the environment is one it can serve), then :meth:`act` once per step.

    ``obs_mode`` names the observation mode the policy reads; ``"goal"`` means it reads the
    environment's state instead, so any mode works.
    """

    obs_mode: str = "paper"

    def reset(self, env: Any) -> None:
        """Prepare for an episode of ``env`` (already reset); raise ValueError if it cannot serve it."""

    def resume(self, env: Any) -> None:
        """Go on with the episode under way in ``env``, reset to its next state (the nodes' model
        environment is reset for every decision); a policy with no memory just calls :meth:`reset`."""
        self.reset(env)

    def act(self, obs: np.ndarray, deterministic: bool = True) -> Any:
        """The action for observation ``obs`` (an int, or a 0-d integer array)."""
        raise NotImplementedError

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Stable-Baselines3-style ``predict``: ``(action, state)``."""
        return np.asarray(self.act(observation, deterministic)), state


class SB3Policy(Policy):
    """A Stable-Baselines3 model (e.g. a per-scenario A2C run) as an acting policy.

    :param model: the loaded model
    :param source: where it came from, for messages
    :param obs_mode: the observation mode it was trained on
    """

    def __init__(self, model: Any, source: str = "<model>", obs_mode: str = "paper") -> None:
        self.model = model
        self.source = source
        self.obs_mode = obs_mode

    @classmethod
    def load(cls, path: str | Path, obs_mode: str = "paper", device: str = "cpu") -> SB3Policy:
        """Load a model zip (:func:`rlslm_ros.core.model_files.load_sb3_model`)."""
        return cls(load_sb3_model(path, device), str(path), obs_mode)

    def reset(self, env: Any) -> None:
        """Refuse an environment whose observation shape or action count the model was not trained for.

        :raises ModelFileError: naming the model and both shapes
        """
        from rlslm_ros.core.features import GeneralistObservation
        from rlslm_ros.core.model_files import manifest_path, read_manifest

        expected = env.observation_space.shape
        got = self.model.observation_space.shape
        if got != expected:
            hint = "a different number of persons or observation mode"
            if got == (GeneralistObservation().size,):
                manifest = str(manifest_path(self.source))
                found = read_manifest(self.source) if Path(self.source).suffix == ".zip" else {}
                hint = (f"the generalist's size: its manifest {manifest!r} has format {found.get('format')!r}" if found
                        else f"the generalist's size: a generalist model needs its manifest {manifest!r}")
            raise ModelFileError(
                f"model file {self.source!r} expects observations of shape {got}, but this scenario's environment "
                f"gives {expected} ({hint})"
            )
        n_actions = getattr(env.action_space, "n", None)
        if getattr(self.model.action_space, "n", None) != n_actions:
            raise ModelFileError(
                f"model file {self.source!r} has {self.model.action_space} actions, expected Discrete({n_actions})"
            )

    def act(self, obs: np.ndarray, deterministic: bool = True) -> Any:
        action, _state = self.model.predict(obs, deterministic=deterministic)
        return action


# the model environment's persons: as they stand, or walking on at their velocities
_STANDING = CrowdParams()
_WALKING_ON = CrowdParams(model="constant_velocity")


class StepPolicy:
    """What the nodes call: the next move from the robot, the goal, the persons and the map.

    :param policy: the acting policy
    :param world: the static map (None: unbounded free space); :meth:`with_world` swaps it
    :param task: step length and time, headings, radii
    :param slm_params: SLM constants of the model environment (default: the policy's own
        ``slm_params`` when it has one, else the full SLM)
    """

    def __init__(self, policy: Policy, world: StaticMap | None = None, task: TaskParams = TaskParams(),
                 slm_params: SLMParams | None = None) -> None:
        self.policy = policy
        self.world = world
        self.task = task
        self.slm_params = slm_params if slm_params is not None else getattr(policy, "slm_params", SLMParams())
        self.obs_mode = policy.obs_mode
        self._local = threading.local()

    def with_world(self, world: StaticMap | None) -> StepPolicy:
        """The same policy on another map (a new map arrived): a new adapter, so that a plan
        under way in another thread finishes on the map it started with."""
        return StepPolicy(self.policy, world, self.task, self.slm_params)

    @property
    def max_sigma(self) -> float:
        """The largest sigma the policy was trained on (infinite for a planner or a lookahead)."""
        return float(getattr(self.policy, "max_sigma", math.inf))

    def _thread_state(self, first: Scenario, role: str) -> tuple[Any, Policy]:
        """This thread's model environment and policy copy for ``role``: the steps toward a goal
        (whose policy keeps its memory from one step to the next) or a planned rollout."""
        local = self._local
        if not hasattr(local, role):
            from rlslm_ros.core.env import SocialNavEnv

            env = SocialNavEnv(first, slm_params=self.slm_params, task=self.task, obs_mode=self.obs_mode)
            setattr(local, role, (env, copy.copy(self.policy)))
        return getattr(local, role)

    def _scenario(self, start: tuple[float, float], goal: tuple[float, float], persons: tuple[Person, ...]) -> Scenario:
        crowd = _WALKING_ON if any(p.is_moving for p in persons) else _STANDING
        return Scenario("state", start, goal, persons, static_map=self.world, crowd=crowd)

    def model_env(self, robot_xy: Any, goal_xy: Any, persons: Any, sigma: float,
                  role: str = "plan") -> tuple[Any, Policy, np.ndarray]:
        """This thread's model environment reset to the given state, its policy, and the observation.

        :param robot_xy: robot position (m), shape (2,)
        :param goal_xy: goal position (m), shape (2,)
        :param persons: shape (k, 3): x (m), y (m), yaw (rad); or (k, 5) with velocities (m/s),
            which the model environment extrapolates
        :param sigma: weight of social comfort
        :param role: ``"plan"``: a fresh episode (:meth:`Policy.reset`); ``"step"``: the next step
            toward the goal of the previous ``"step"`` call, which the policy resumes
            (:meth:`Policy.resume`; a new goal starts a new episode)
        """
        if role not in ("plan", "step"):
            raise ValueError(f"role must be 'plan' or 'step', got {role!r}")
        robot = np.asarray(robot_xy, dtype=np.float64).reshape(2)
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        rows = np.asarray(persons, dtype=np.float64)
        rows = rows.reshape(len(rows), -1) if rows.size else np.zeros((0, 3))
        people = tuple(Person(*r[:5]) for r in rows.tolist())
        state = self._scenario((float(robot[0]), float(robot[1])), (float(goal[0]), float(goal[1])), people)
        env, policy = self._thread_state(state, role)
        obs, _ = env.reset(options={"scenario": state, "sigma": float(sigma)})
        last_goal = getattr(self._local, "goal", None)
        same_goal = role == "step" and last_goal is not None and float(np.max(np.abs(last_goal - goal))) <= 1e-6
        if same_goal:
            policy.resume(env)
        else:
            policy.reset(env)
        if role == "step":
            self._local.goal = goal
        return env, policy, obs

    def next_step(self, robot_xy: Any, robot_yaw: float, goal_xy: Any, persons: Any,
                  sigma: float) -> tuple[float, float]:
        """The next move: (length (m), heading (rad, in (-pi, pi])), a full or half step along one
        of the discrete headings, or a stay (length 0, the robot's yaw).

        :param robot_xy: robot position (m), shape (2,)
        :param robot_yaw: robot yaw (rad): the heading of a stay
        :param goal_xy: goal position (m), shape (2,)
        :param persons: shape (k, 3) or (k, 5) (see :meth:`model_env`)
        :param sigma: weight of social comfort
        """
        if not math.isfinite(float(sigma)) or sigma < 0:
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
        env, policy, obs = self.model_env(robot_xy, goal_xy, persons, sigma, role="step")
        length, k = env.motion_of_action(int(policy.act(obs)))
        if k is None or length <= 0:
            return 0.0, float(robot_yaw)
        yaw = self.task.heading_yaw_rad(k)
        return float(length), yaw if yaw <= math.pi else yaw - 2 * math.pi

    def warm_up(self) -> float:
        """Decide once among standing and walking persons on a small map with a pillar, and let the
        policy warm up its own parts (``policy.warm_up()``, when it has one), so that the compiled
        (numba) kernels are loaded, or compiled on a machine's first run, before the robot moves
        rather than at the first decision that needs them.

        :return: the seconds it took
        """
        started = time.perf_counter()
        room = StaticMap.from_obstacles([Obstacle("circle", center=(2.0, 2.0), radius_m=0.4)],
                                        base=StaticMap.room(4.0, 4.0, 0.1))
        persons = np.array([[3.0, 1.0, math.pi, 0.0, 0.0], [1.0, 3.0, 0.0, 0.5, 0.0]])
        scratch = StepPolicy(copy.copy(self.policy), room, self.task, self.slm_params)
        scratch.next_step((0.6, 0.6), 0.0, (3.4, 3.4), persons[:1], 1.0)
        scratch.next_step((0.6, 0.6), 0.0, (3.4, 3.4), persons, 1.0)
        own = getattr(self.policy, "warm_up", None)
        if callable(own):
            own()
        return time.perf_counter() - started

    def next_yaw(self, robot_xy: Any, robot_yaw: float, goal_xy: Any, persons: Any, sigma: float) -> float:
        """The heading (rad) of :meth:`next_step` (the robot's yaw for a stay)."""
        return self.next_step(robot_xy, robot_yaw, goal_xy, persons, sigma)[1]

    def rollout(self, robot_xy: Any, goal_xy: Any, persons: Any, sigma: float, max_steps: int) -> np.ndarray:
        """The policy rolled forward from the robot (one :func:`run_from`), the persons standing
        or walking at their given velocities.

        The path starts at the robot; it ends at the goal when the episode reaches it, and before
        the step that collides when it collides.

        :param robot_xy: robot position (m), shape (2,)
        :param goal_xy: goal position (m), shape (2,)
        :param persons: shape (k, 3) or (k, 5)
        :param sigma: weight of social comfort
        :param max_steps: step limit of the rollout
        :return: shape (n, 2), metres
        """
        from rlslm_ros.core.episode import run_from

        env, policy, obs = self.model_env(robot_xy, goal_xy, persons, sigma)
        episode = run_from(env, policy, obs, max_steps=int(max_steps))
        if episode.reason == "goal":
            return np.vstack([episode.path, env.goal_xy])
        if episode.reason in ("collision_map", "collision_person"):
            return episode.path[:-1]
        return episode.path

    def predicted_path(self, robot_xy: Any, robot_yaw: float, goal_xy: Any, persons: Any, sigma: float,
                       max_steps: int) -> np.ndarray:
        """:meth:`rollout`, smoothed with the paper's post-processing (start and end kept in place).

        :param robot_yaw: robot yaw (rad); the environment's policies do not use it
        """
        path = self.rollout(robot_xy, goal_xy, persons, sigma, max_steps)
        return smooth_path(path, self.task.smoothing_sigma_samples)
