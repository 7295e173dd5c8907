"""``TeacherA2C``: SB3's A2C with an auxiliary imitation step after every update.

A teacher has ``imitation_batch(rollout_obs) -> (observations, actions)``
(:class:`~rlslm_ros.training.teacher.OptimumTeacher`,
:class:`~rlslm_ros.training.teacher.DemoReplay`). With no teacher (it may be set later, as
``model.teacher``) or ``teacher_coef == 0`` the update is plain A2C. The teacher is training-only
state: it is not saved, so a saved model loads as a plain A2C actor.
"""

from __future__ import annotations

from typing import Any

import torch as th
import torch.nn.functional as F
from stable_baselines3 import A2C

__all__ = ["TeacherA2C"]


class TeacherA2C(A2C):
    """A2C plus ``teacher_coef`` x cross-entropy toward a teacher's actions.

    :param teacher: the label source, or None
    :param teacher_coef: weight of the imitation loss (>= 0)
    """

    def __init__(self, *args: Any, teacher: Any = None, teacher_coef: float = 0.0, **kwargs: Any) -> None:
        if not teacher_coef >= 0:
            raise ValueError(f"teacher_coef must be >= 0, got {teacher_coef!r}")
        self.teacher = teacher
        self.teacher_coef = float(teacher_coef)
        super().__init__(*args, **kwargs)

    def train(self) -> None:
        super().train()
        if self.teacher is None or self.teacher_coef == 0:
            return
        rollout_obs = self.rollout_buffer.observations.reshape(-1, *self.observation_space.shape)
        obs_np, labels_np = self.teacher.imitation_batch(rollout_obs)
        obs = th.as_tensor(obs_np, device=self.device)
        labels = th.as_tensor(labels_np, device=self.device)
        logits = self.policy.get_distribution(obs).distribution.logits
        loss = self.teacher_coef * F.cross_entropy(logits, labels)
        self.policy.optimizer.zero_grad()
        loss.backward()
        th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
        self.policy.optimizer.step()
        self.logger.record("train/teacher_loss", loss.item())

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "teacher"]
