"""Step policies: which of the 20 discrete headings the next 0.45 m step takes (ROS-free).

:class:`StepPolicy` is the interface the policy node calls. :class:`GreedySLMPolicy` is the
working fallback: an exhaustive short-horizon lookahead over the discrete headings that
maximises DESIGN.md section 3's step reward ``progress - alpha - sigma * R_s`` (discounted by
gamma), never stepping out of the room or onto a person. :func:`load_policy` opens a trained
model file; :func:`rollout` rolls any policy forward into a predicted path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from rlslm_ros.core.generalist_policy import ModelFileError
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.paths import smooth_path
from rlslm_ros.core.scenario import Room
from rlslm_ros.core.slm import as_persons_array, discomfort

__all__ = [
    "StepPolicy",
    "GreedySLMPolicy",
    "PolicyLoadError",
    "load_policy",
    "heading_yaws_rad",
    "snap_yaw_rad",
    "rollout",
    "predicted_path",
]

# Exhaustive lookahead costs n_headings**horizon evaluations; 3 (8000) is the sensible limit.
MAX_LOOKAHEAD_STEPS = 3


@runtime_checkable
class StepPolicy(Protocol):
    """Chooses the heading of the next step."""

    def next_yaw(
        self, robot_xy: np.ndarray, robot_yaw: float, goal_xy: np.ndarray, persons: np.ndarray, sigma: float
    ) -> float:
        """Heading (rad) of the next step, one of the discrete headings ``2*pi*k/n_headings``.

        :param robot_xy: robot position (m), shape (2,)
        :param robot_yaw: robot yaw (rad)
        :param goal_xy: goal position (m), shape (2,)
        :param persons: shape (k, 3): x (m), y (m), yaw (rad)
        :param sigma: weight of the social discomfort term
        """
        ...


# A model file that exists but cannot be used (one-line message naming the file).
PolicyLoadError = ModelFileError


def heading_yaws_rad(task: TaskParams = TaskParams()) -> np.ndarray:
    """The discrete headings ``2*pi*k/n`` (rad), shape (n_headings,)."""
    return 2.0 * np.pi * np.arange(task.n_headings) / task.n_headings


def snap_yaw_rad(yaw_rad: float, task: TaskParams = TaskParams()) -> float:
    """The discrete heading (rad, in [0, 2*pi)) nearest to ``yaw_rad``."""
    k = int(round(float(yaw_rad) / (2.0 * math.pi) * task.n_headings)) % task.n_headings
    return task.heading_yaw_rad(k)


@dataclass(frozen=True)
class GreedySLMPolicy:
    """Short-horizon lookahead over the discrete headings on the paper's step reward.

    Every sequence of ``horizon`` steps is scored with ``sum_t gamma^t r_t`` where
    ``r_t = (D_{t-1} - D_t)/l - alpha - sigma * R_s`` (R_s with the agent heading along the
    step), ``+C`` ends a sequence when the goal is within one step, and a step leaving the room
    or ending within ``person_clearance_m`` of a person is excluded. The first step of the best
    sequence is taken.

    :param task: step length, headings, alpha, gamma, C and clearance
    :param slm: SLM constants for R_s
    :param room: steps must stay inside it; None for no bounds
    :param horizon: lookahead depth in steps, 1..3
    """

    task: TaskParams = field(default_factory=TaskParams)
    slm: SLMParams = field(default_factory=SLMParams)
    room: Room | None = field(default_factory=Room)
    horizon: int = 2

    def __post_init__(self) -> None:
        if not 1 <= int(self.horizon) <= MAX_LOOKAHEAD_STEPS:
            raise ValueError(f"horizon must be 1..{MAX_LOOKAHEAD_STEPS}, got {self.horizon}")

    def _step_rewards(
        self, xy: np.ndarray, goal_xy: np.ndarray, persons: np.ndarray, sigma: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Expand positions ``xy`` (..., 2) by every heading: new positions (..., n, 2), reward,
        goal-reached mask and forbidden mask, each (..., n)."""
        task = self.task
        yaws = heading_yaws_rad(task)
        unit = np.stack([np.cos(yaws), np.sin(yaws)], axis=-1)
        new_xy = xy[..., None, :] + task.step_length_m * unit
        d_old = np.linalg.norm(xy - goal_xy, axis=-1)[..., None]
        d_new = np.linalg.norm(new_xy - goal_xy, axis=-1)
        social = discomfort(new_xy, np.broadcast_to(yaws, d_new.shape), persons, self.slm)
        reward = (d_old - d_new) / task.step_length_m - task.alpha - sigma * social
        reached = d_new < task.step_length_m
        reward = reward + np.where(reached, task.terminal_reward, 0.0)
        forbidden = np.zeros(d_new.shape, dtype=bool)
        if self.room is not None:
            forbidden |= (new_xy[..., 0] < 0) | (new_xy[..., 0] > self.room.width_m)
            forbidden |= (new_xy[..., 1] < 0) | (new_xy[..., 1] > self.room.height_m)
        if len(persons):
            gaps = np.linalg.norm(new_xy[..., None, :] - persons[:, :2], axis=-1).min(axis=-1)
            forbidden |= gaps < task.person_clearance_m
        return new_xy, reward, reached, forbidden

    def sequence_values(self, robot_xy: np.ndarray, goal_xy: np.ndarray, persons: np.ndarray, sigma: float) -> np.ndarray:
        """Best discounted value of each first heading, shape (n_headings,); -inf if forbidden."""
        xy = np.asarray(robot_xy, dtype=np.float64).reshape(2)
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        ppl = as_persons_array(persons)
        # Depth-first over the horizon, vectorised per level: level t holds n**t sequences.
        positions, value, alive = xy, np.zeros(()), np.ones((), dtype=bool)
        totals: np.ndarray | None = None
        discount = 1.0
        for _ in range(int(self.horizon)):
            positions, reward, reached, forbidden = self._step_rewards(positions, goal, ppl, sigma)
            value = value[..., None] + np.where(alive[..., None], discount * reward, 0.0)
            value = np.where(alive[..., None] & forbidden, -np.inf, value)
            alive = alive[..., None] & ~reached & ~forbidden
            discount *= self.task.gamma
            totals = value
        assert totals is not None
        return totals.reshape(self.task.n_headings, -1).max(axis=1)

    def next_yaw(
        self, robot_xy: np.ndarray, robot_yaw: float, goal_xy: np.ndarray, persons: np.ndarray, sigma: float
    ) -> float:
        """See :meth:`StepPolicy.next_yaw`. When every step is forbidden it heads for the goal."""
        if not math.isfinite(float(sigma)) or sigma < 0:
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
        values = self.sequence_values(robot_xy, goal_xy, persons, float(sigma))
        if not np.isfinite(values).any():
            delta = np.asarray(goal_xy, dtype=np.float64) - np.asarray(robot_xy, dtype=np.float64)
            return snap_yaw_rad(math.atan2(delta[1], delta[0]), self.task)
        return self.task.heading_yaw_rad(int(np.argmax(values)))


def load_policy(model_path: str | Path, room: Room = Room()) -> StepPolicy:
    """Open a trained generalist model file as a :class:`StepPolicy`.

    :param model_path: a generalist Stable-Baselines3 A2C zip (``rlslm-train --generalist``)
    :param room: the room whose walls the policy keeps to
    :raises FileNotFoundError: when the file does not exist
    :raises PolicyLoadError: when it is a directory or empty, truncated, not a zip, corrupt, not a
        Stable-Baselines3 model, a model of another algorithm (PPO, DQN, ...), its manifest is of
        another format or observation size, or the model has another observation shape or action
        count (e.g. a per-scenario paper-mode model); the one-line message names the file and
        the problem (:mod:`rlslm_ros.core.generalist_policy`)
    """
    from rlslm_ros.core.generalist_policy import GeneralistPolicy  # imports torch only when used

    return GeneralistPolicy.load(model_path, room=room)


def rollout(
    policy: StepPolicy,
    start_xy: np.ndarray,
    start_yaw: float,
    goal_xy: np.ndarray,
    persons: np.ndarray,
    sigma: float,
    max_steps: int,
    task: TaskParams = TaskParams(),
    room: Room | None = None,
) -> np.ndarray:
    """Roll ``policy`` forward with static persons until the goal is within one step.

    :param policy: the step policy
    :param start_xy: start (m), shape (2,)
    :param start_yaw: start yaw (rad)
    :param goal_xy: goal (m), shape (2,)
    :param persons: shape (k, 3)
    :param sigma: social weight passed to the policy
    :param max_steps: step limit
    :param task: step length
    :param room: stop when a step leaves it (None: no check)
    :return: shape (n, 2) from the start; ends at the goal when it was reached
    """
    xy = np.asarray(start_xy, dtype=np.float64).reshape(2).copy()
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
    yaw = float(start_yaw)
    points = [xy.copy()]
    for _ in range(int(max_steps)):
        if np.linalg.norm(goal - xy) < task.step_length_m:
            points.append(goal.copy())
            break
        yaw = float(policy.next_yaw(xy, yaw, goal, persons, sigma))
        xy = xy + task.step_length_m * np.array([math.cos(yaw), math.sin(yaw)])
        if room is not None and not room.contains(float(xy[0]), float(xy[1])):
            break
        points.append(xy.copy())
    return np.asarray(points)


def predicted_path(
    policy: StepPolicy,
    start_xy: np.ndarray,
    start_yaw: float,
    goal_xy: np.ndarray,
    persons: np.ndarray,
    sigma: float,
    max_steps: int,
    task: TaskParams = TaskParams(),
    room: Room | None = None,
) -> np.ndarray:
    """:func:`rollout` smoothed with the paper's post-processing (start and end kept in place)."""
    raw = rollout(policy, start_xy, start_yaw, goal_xy, persons, sigma, max_steps, task, room)
    return smooth_path(raw, task.smoothing_sigma_samples)
