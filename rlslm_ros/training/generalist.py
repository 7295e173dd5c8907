"""Training the generalist: one A2C policy for any map, any crowd, walking or not, and any sigma.

``rlslm-train --generalist`` runs four seeded stages (cleanrl style: one seed fixes them all) on
the training scene distribution of :mod:`rlslm_ros.training.scene_mix` (free space, buildings,
walking persons and CrowdNav-style crossings; 0-12 persons):

1. **Demonstrations.** The SLM-optimal oracle (:class:`rlslm_ros.planning.follower.OraclePolicy`)
   drives ``demo_scenes`` training scenes in the generalist environment, each at a sigma drawn
   from ``sigma_range`` (a share ``sigma_dense_share`` uniform on the paper's [0, 2], the rest
   log-uniform up to 24). Each step becomes an (observation, action) pair, the observation as the
   environment builds it for the policy. Among walking persons the oracle plans in space and
   time against the crowd's actual future (a privileged teacher), and replans where the crowd
   reacts to the robot.
2. **Behaviour cloning.** The paper's A2C actor (``net_arch=[64,128,256,128,64]``) is fitted
   to the pairs by cross-entropy.
3. **DAgger.** In each round the current policy drives ``dagger_episodes`` new scenes, with the
   shield on as deployed. The oracle, replanning from every ``dagger_label_every``-th visited
   state (the episode replayed to that state, crowd included), labels what it would do there,
   and the next ``label_suffix_steps`` moves of its plan add pairs near the policy's own states.
   The actor is refitted on all pairs so far, and the critic on the discounted returns of those
   episodes, so that fine-tuning starts from a critic that knows the task. After
   ``dagger_rounds`` rounds on the whole mix come the ``dagger_phases`` (:class:`DaggerPhase`),
   each with rounds on a mix of its own: by default buildings with sigma leaning large, then
   free space with most scenes HRSC-like. Last, the actor starts again from its initial weights
   and is fitted on all the pairs for ``refit_epochs`` epochs (so the last round's own refit is
   skipped: it would be discarded).
4. **A2C fine-tuning** (off unless ``a2c_steps`` > 0). SB3's A2C, with its RMSprop optimiser,
   trains on ``n_envs`` SubprocVecEnv copies of the generalist environment (training scenes,
   sigma drawn per episode). After every A2C update, one cross-entropy step on a minibatch of
   the oracle's pairs (weight ``a2c_imitation_coef``) keeps it from forgetting the warm start.
   It is evaluated on held-out validation scenes every ``eval_every`` steps. The best checkpoint
   of the whole run, the warm start included, is kept.

The oracle stages run in one process pool (``workers``) kept for the whole run, or on a Ray
cluster (``ray_address``), through a :class:`~rlslm_ros.core.parallel.JobRunner`: each DAgger
episode goes to the oracle as soon as it ends, so the labelling overlaps the round's rollouts.
Each job names its scene by seed, so only seeds, sigmas and actions travel. The validation scenes
come from ``VALIDATION_SEEDS``, and the benchmark's test scenes from ``EVAL_SEEDS``; training
never draws from either.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import platform
import random
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from rlslm_ros import __version__
from rlslm_ros.core.buildings import BUILDING_KINDS
from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.episode import run_episode
from rlslm_ros.core.features import PAPER_SIGMA_MAX, SIGMA_MAX, GeneralistObservation, SigmaDistribution
from rlslm_ros.core.generalist import GeneralistPolicy
from rlslm_ros.core.model_files import GENERALIST_FORMAT, write_manifest
from rlslm_ros.core.parallel import JobRunner
from rlslm_ros.core.params import SLMParams
from rlslm_ros.core.policy import Policy
from rlslm_ros.core.random_scenes import TRAIN_SEEDS, VALIDATION_SEEDS, SceneConfig
from rlslm_ros.planning.follower import OraclePolicy
from rlslm_ros.planning.scoring import oracle_plans, score_policy
from rlslm_ros.training.scene_mix import SceneMix, mix_scene
from rlslm_ros.training.teacher import DemoReplay, teacher_a2c_class

__all__ = ["GeneralistConfig", "DaggerPhase", "DEFAULT_DAGGER_PHASES", "train_generalist", "generalist_score"]

PAPER_NET_ARCH = (64, 128, 256, 128, 64)
# Training scenes are numbered from here on: the demonstrations', then DAgger's, then A2C's.
DAGGER_SEED_OFFSET = 10_000_000
A2C_SEED_OFFSET = 20_000_000
# DAgger's driver takes the policy's most likely action this often, and samples otherwise.
DAGGER_GREEDY_SHARE = 0.7
OBS_MODE = "generalist"


@dataclass(frozen=True)
class DaggerPhase:
    """DAgger rounds after the first ones, on a scene distribution of their own.

    Each field left None keeps the run's setting of the same name; the others replace it for the
    phase's episodes (the demonstrations, the validation scenes and the fits are unchanged).

    :param name: the phase's label in the logs and ``training.csv``
    :param rounds: DAgger rounds of the phase
    :param dagger_episodes: policy episodes per round
    :param kind_weights: relative odds of the building kinds
    :param hrsc_like_share: share of the free-space scenes that are HRSC-like
    :param moving_share: share of the scenes whose persons walk
    :param crossing_share: share of CrowdNav-style crossings
    :param sigma_dense_share: share of the sigma draws uniform on [low, 2]
    """

    name: str
    rounds: int
    dagger_episodes: int | None = None
    kind_weights: tuple[float, ...] | None = None
    hrsc_like_share: float | None = None
    moving_share: float | None = None
    crossing_share: float | None = None
    sigma_dense_share: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a DAgger phase needs a non-empty name, got {self.name!r}")
        if isinstance(self.rounds, bool) or not isinstance(self.rounds, int) or self.rounds < 0:
            raise ValueError(f"DAgger phase {self.name!r}: rounds must be an integer >= 0, got {self.rounds!r}")
        if self.kind_weights is not None:
            object.__setattr__(self, "kind_weights", tuple(self.kind_weights))

    @classmethod
    def from_dict(cls, data: Any) -> DaggerPhase:
        """A phase from a YAML mapping; unknown keys are refused with a one-line reason."""
        fields = [f.name for f in dataclasses.fields(cls)]
        if not isinstance(data, dict) or "name" not in data or "rounds" not in data:
            raise ValueError(f"setting 'dagger_phases': each phase is a mapping with a name and rounds, got {data!r}")
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ValueError(f"DAgger phase {data['name']!r}: unknown keys {unknown}; expected some of {fields}")
        return cls(**data)

    def settings(self) -> dict[str, Any]:
        """The run settings this phase replaces."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in ("name", "rounds") and v is not None}


# After the first rounds on the whole mix: buildings only, sigma leaning large (where paths bend
# most for comfort), then free space with most scenes HRSC-like (the person on the line facing
# across it, where the side of the pass matters most).
DEFAULT_DAGGER_PHASES = (
    DaggerPhase("buildings", 2, kind_weights=(1.0, 1.5, 1.5, 1.0, 1.0, 0.0), moving_share=0.0, crossing_share=0.0,
                sigma_dense_share=0.3),
    DaggerPhase("hrsc", 3, kind_weights=(0.0, 0.0, 0.0, 0.0, 0.0, 1.0), moving_share=0.0, crossing_share=0.0,
                hrsc_like_share=0.8),
)


@dataclass(frozen=True)
class GeneralistConfig:
    """Every setting of one generalist run.

    :param seed: seeds numpy, torch, the scenes, the environments and the evaluation
    :param demo_scenes: oracle-driven scenes for behaviour cloning
    :param dagger_rounds: DAgger rounds on the whole mix after behaviour cloning
    :param dagger_phases: then these :class:`DaggerPhase` s, in order, each on a mix of its own
    :param dagger_episodes: policy episodes per DAgger round
    :param dagger_label_every: the oracle labels every k-th visited state
    :param label_suffix_steps: each label's plan adds its next this many moves as pairs
    :param dagger_max_steps: an aborted DAgger episode stops after this many steps
    :param bc_epochs: epochs of the first fit
    :param dagger_epochs: epochs of each refit
    :param refit_epochs: after the last DAgger round, the actor starts again from its initial
        weights and is fitted on all the pairs for this many epochs (0 skips it): the refits of
        the rounds, each a few epochs on the growing set, leave it under-fitted
    :param bc_learning_rate: Adam learning rate of the supervised fits
    :param bc_batch: minibatch size of the supervised fits
    :param a2c_steps: environment steps of A2C fine-tuning (0, the default, skips it: on the
        full mix it did not improve on the warm start)
    :param a2c_learning_rate: RMSprop learning rate of fine-tuning
    :param a2c_imitation_coef: weight of one cross-entropy step on a minibatch of the oracle's
        pairs after each A2C update (:class:`~rlslm_ros.training.teacher.DemoReplay`); 0 is plain
        A2C, which forgets the warm start
    :param n_envs: SubprocVecEnv copies (both cores)
    :param n_steps: steps per environment per A2C update
    :param gamma: discount factor of the critic and A2C
    :param ent_coef: entropy bonus of A2C
    :param sigma_range: sigma is drawn from this range per scene / episode
    :param sigma_dense_share: the share of draws uniform on [low, 2] (the paper's range); the
        rest are log-uniform on [2, high], where paths lengthen for comfort (1: plain uniform)
    :param max_persons: most persons in a training scene
    :param slm_variant: the SLM the oracle plans under and the probes and reward use: ``full``,
        ``wo_hrsc``, ``wo_hisc`` or ``wo_cac`` (the paper's ablations)
    :param mirror_pairs: fit the actor on every oracle pair and on its reflection across the
        reference heading (:meth:`GeneralistObservation.mirror`), so that no side of a detour is
        preferred by the data's chance
    :param hrsc_like_share: share of the free-space scenes that are HRSC-like (one person on the
        line, facing across it; :class:`~rlslm_ros.core.random_scenes.SceneConfig`)
    :param kind_weights: relative odds of the building kinds
        (:data:`~rlslm_ros.core.buildings.BUILDING_KINDS`: room near walls, corridor, doorway,
        office, lobby, free space)
    :param moving_share: share of the building and free-space scenes whose persons walk
    :param crossing_share: share of CrowdNav-style crossings
    :param oracle_max_expansions: the teacher gives up an optimal search after this many expansions
        (0: never) ...
    :param oracle_fallback_weight: ... and searches again with its heuristic weighted by this (a
        path at most that factor worse; crowded crossings at large sigma need it) ...
    :param oracle_fallback_max_expansions: ... for at most this many expansions (0: never give up).
        A state it still finds no path from is not labelled
    :param eval_scenes: validation scenes per evaluation
    :param eval_sigmas: sigmas of each evaluation
    :param eval_every: A2C steps between evaluations
    :param workers: processes for the oracle stages
    :param device: torch device
    :param resume_from: a previous run folder: start from its best checkpoint and its pairs
        (``pairs.npz``) and run only DAgger and fine-tuning ("" starts afresh)
    """

    seed: int = 0
    demo_scenes: int = 2500
    dagger_rounds: int = 4
    dagger_phases: tuple[DaggerPhase, ...] = DEFAULT_DAGGER_PHASES
    dagger_episodes: int = 350
    dagger_label_every: int = 3
    label_suffix_steps: int = 3
    dagger_max_steps: int = 150
    bc_epochs: int = 15
    dagger_epochs: int = 8
    refit_epochs: int = 45
    bc_learning_rate: float = 1e-3
    bc_batch: int = 512
    a2c_steps: int = 0
    a2c_learning_rate: float = 5e-5
    a2c_imitation_coef: float = 1.0
    n_envs: int = 2
    n_steps: int = 10
    gamma: float = 0.8
    ent_coef: float = 0.0
    sigma_range: tuple[float, float] = (0.0, SIGMA_MAX)
    sigma_dense_share: float = 0.6
    max_persons: int = 12
    slm_variant: str = "full"
    hrsc_like_share: float = 0.15
    mirror_pairs: bool = True
    kind_weights: tuple[float, ...] = (1.0, 1.5, 1.5, 1.0, 1.0, 2.0)
    moving_share: float = 0.35
    crossing_share: float = 0.25
    oracle_max_expansions: int = 50_000
    oracle_fallback_weight: float = 2.0
    oracle_fallback_max_expansions: int = 100_000
    eval_scenes: int = 48
    eval_sigmas: tuple[float, ...] = (0.5, 2.0, 8.0)
    eval_every: int = 5_000
    workers: int = 2
    device: str = "auto"
    resume_from: str = ""
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        def plain(values: dict[str, Any]) -> dict[str, Any]:
            return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}

        out = plain(dataclasses.asdict(self))
        out["dagger_phases"] = [plain(phase) for phase in out["dagger_phases"]]
        return out

    def with_overrides(self, overrides: dict[str, Any]) -> GeneralistConfig:
        """A copy with fields replaced, each value checked against the field's type.

        :raises ValueError: on an unknown field or a value of the wrong type
        """
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in fields:
                raise ValueError(f"unknown generalist setting {key!r}; expected one of {sorted(fields)}")
            current = getattr(self, key)
            if key == "dagger_phases":
                if not isinstance(value, (list, tuple)):
                    raise ValueError(f"setting 'dagger_phases' expects a list of phases, got {value!r}")
                value = tuple(p if isinstance(p, DaggerPhase) else DaggerPhase.from_dict(p) for p in value)
                for phase in value:
                    self.for_phase(phase).scene_mix()  # each phase's settings are checked here
            elif isinstance(current, tuple):
                if not isinstance(value, (list, tuple)) or not all(isinstance(v, (int, float)) for v in value):
                    raise ValueError(f"setting {key!r} expects a list of numbers, got {value!r}")
                value = tuple(float(v) for v in value)
            elif isinstance(current, bool) or isinstance(current, str):
                if not isinstance(value, type(current)):
                    raise ValueError(f"setting {key!r} expects a {type(current).__name__}, got {value!r}")
            elif isinstance(current, int):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
                    raise ValueError(f"setting {key!r} expects an integer, got {value!r}")
                value = int(value)
            elif isinstance(current, float):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise ValueError(f"setting {key!r} expects a finite number, got {value!r}")
                value = float(value)
            changes[key] = value
        return dataclasses.replace(self, **changes)

    def for_phase(self, phase: DaggerPhase) -> GeneralistConfig:
        """The settings of ``phase``'s rounds: these, with the phase's own in place of the run's."""
        return self.with_overrides(phase.settings())

    def __post_init__(self) -> None:
        SLMParams.variant(self.slm_variant)  # a bad name fails here, before any work
        if not 0.0 <= self.hrsc_like_share <= 1.0:
            raise ValueError(f"setting 'hrsc_like_share' must lie in [0, 1], got {self.hrsc_like_share!r}")
        if len(self.sigma_range) != 2 or not 0.0 <= self.sigma_range[0] <= self.sigma_range[1] <= SIGMA_MAX:
            raise ValueError(f"setting 'sigma_range' must be [low, high] with 0 <= low <= high <= {SIGMA_MAX:g} "
                             f"(the generalist observation's range), got {list(self.sigma_range)!r}")
        self.sigma_distribution()  # checks sigma_dense_share

    def sigma_distribution(self) -> SigmaDistribution:
        """The per-scene / per-episode sigma distribution."""
        if self.sigma_dense_share >= 1.0:
            return SigmaDistribution.uniform(*self.sigma_range)
        return SigmaDistribution(self.sigma_range[0], self.sigma_range[1], PAPER_SIGMA_MAX, self.sigma_dense_share)

    def slm_params(self) -> SLMParams:
        """The SLM constants of ``slm_variant``."""
        return SLMParams.variant(self.slm_variant)

    def scene_mix(self) -> SceneMix:
        """The training scene distribution (validation scenes are drawn from it too, on their own seeds)."""
        if len(self.kind_weights) != len(BUILDING_KINDS):
            raise ValueError(f"setting 'kind_weights' needs {len(BUILDING_KINDS)} weights "
                             f"({', '.join(BUILDING_KINDS)}), got {list(self.kind_weights)!r}")
        mix = SceneMix()
        building = dataclasses.replace(
            mix.building, kind_weights=tuple(self.kind_weights), max_persons=self.max_persons,
            free=SceneConfig(max_persons=self.max_persons, hrsc_like_share=self.hrsc_like_share),
        )
        return dataclasses.replace(mix, building=building, moving_share=self.moving_share,
                                   crossing_share=self.crossing_share,
                                   crossing_humans=(1, max(1, min(self.max_persons, mix.crossing_humans[1]))))

    def scene_job(self, scene_seed: int, sigma: float, mix: SceneMix | None = None) -> _SceneJob:
        """The job that names training scene ``scene_seed`` at ``sigma`` for a worker."""
        return _SceneJob(scene_seed, mix if mix is not None else self.scene_mix(), float(sigma), self.slm_params(),
                         self.oracle_max_expansions, self.oracle_fallback_weight,
                         self.oracle_fallback_max_expansions)


# --- the oracle's jobs (module-level: they run in pool workers or on Ray) -------------------------

@dataclass(frozen=True)
class _SceneJob:
    """What a worker needs to rebuild an episode: the scene's seed, the mix, sigma and the reset seed."""

    scene_seed: int
    mix: SceneMix
    sigma: float
    params: SLMParams
    max_expansions: int
    fallback_weight: float
    fallback_max_expansions: int

    def teacher(self) -> OraclePolicy:
        return OraclePolicy(max_expansions=self.max_expansions, fallback_weight=self.fallback_weight,
                            fallback_max_expansions=self.fallback_max_expansions)

    def env(self) -> SocialNavEnv:
        env = SocialNavEnv(mix_scene(self.scene_seed, self.mix), sigma=self.sigma, obs_mode=OBS_MODE,
                           slm_params=self.params)
        return env

    def reset(self, env: SocialNavEnv) -> np.ndarray:
        obs, _ = env.reset(seed=self.scene_seed % 2**31, options={"sigma": self.sigma})
        return obs


def _empty_pairs(size: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, size), np.float32), np.zeros(0, np.int64)


def _demo_job(job: _SceneJob) -> tuple[np.ndarray, np.ndarray]:
    """The oracle's (observation, action) pairs on one training scene; none when it finds no path."""
    env = job.env()
    teacher = job.teacher()
    try:
        episode = run_episode(env, teacher, seed=job.scene_seed % 2**31, options={"sigma": job.sigma},
                              keep_observations=True)
    except RuntimeError:
        return _empty_pairs(env.observation_space.shape[0])
    if not episode.success:
        return _empty_pairs(env.observation_space.shape[0])
    return np.asarray(episode.observations, np.float32), np.asarray(episode.actions, np.int64)


@dataclass(frozen=True)
class _LabelJob(_SceneJob):
    """A DAgger episode to relabel: its actions, and the steps whose states get labels."""

    actions: tuple[int, ...] = ()
    label_steps: tuple[int, ...] = ()
    suffix_steps: int = 0


def _label_job(job: _LabelJob) -> tuple[np.ndarray, np.ndarray]:
    """Oracle labels at the given states of a replayed DAgger episode, plus its plans' next moves.

    The episode is replayed from its reset with the recorded actions (its crowd moves exactly as
    it did); at each label step the oracle plans on a fork of the environment from there.
    """
    env = job.env()
    obs = job.reset(env)
    xs: list[np.ndarray] = []
    ys: list[int] = []
    wanted = set(job.label_steps)
    for t in range(max(wanted, default=-1) + 1):
        if t in wanted:
            fork = env.fork()
            teacher = job.teacher()
            try:
                teacher.reset(fork)
            except RuntimeError:
                teacher = None
            here = obs
            for _ in range(1 + job.suffix_steps) if teacher is not None else ():
                action = int(teacher.act(here))
                xs.append(np.asarray(here, np.float32))
                ys.append(action)
                here, _, terminated, truncated, _ = fork.step(action)
                if terminated or truncated:
                    break
        if t < len(job.actions):
            obs, _, terminated, truncated, _ = env.step(job.actions[t])
            if terminated or truncated:
                break
    if not xs:
        return _empty_pairs(env.observation_space.shape[0])
    return np.asarray(xs, np.float32), np.asarray(ys, np.int64)


def _gather(runner: JobRunner, total: int, desc: str, unit: str, progress: bool = True) -> list:
    """The results of the jobs submitted to ``runner`` (``total`` of them), under a progress bar."""
    from tqdm.auto import tqdm

    with tqdm(total=total, desc=desc, unit=unit, disable=not progress) as bar:
        return runner.gather(on_result=lambda i, r: bar.update(1))


def _dagger_round(runner: JobRunner, explorer: _Explorer, cfg: GeneralistConfig, seeds: range,
                  rng: np.random.Generator, desc: str,
                  progress: bool) -> tuple[list, list[tuple[np.ndarray, np.ndarray]]]:
    """One DAgger round: ``explorer`` drives an episode on each scene seed of ``cfg``'s mix (a
    phase's settings, :meth:`GeneralistConfig.for_phase`), and each episode goes to the oracle for
    labels as soon as it ends (the pool labels while the next ones roll out).

    :return: the label jobs' pairs, in seed order, and (observations, discounted returns) of the
        episodes that finished
    """
    from tqdm.auto import tqdm

    mix, sigmas = cfg.scene_mix(), cfg.sigma_distribution()
    values: list[tuple[np.ndarray, np.ndarray]] = []
    with tqdm(total=len(seeds), desc=desc, unit="ep", disable=not progress) as bar:
        for seed in seeds:
            scene_job = cfg.scene_job(seed, sigmas.sample(rng), mix)
            episode = run_episode(scene_job.env(), explorer, seed=seed % 2**31, options={"sigma": scene_job.sigma},
                                  max_steps=cfg.dagger_max_steps, keep_observations=True)
            runner.submit(_label_job, _LabelJob(
                **{f.name: getattr(scene_job, f.name) for f in dataclasses.fields(scene_job)},
                actions=tuple(int(a) for a in episode.actions),
                label_steps=tuple(range(0, episode.steps, cfg.dagger_label_every)),
                suffix_steps=cfg.label_suffix_steps,
            ))
            if episode.finished:  # only finished episodes have true returns
                values.append((np.asarray(episode.observations, np.float32), _discounted(episode.rewards, cfg.gamma)))
            bar.update(1)
    return _gather(runner, len(seeds), "oracle labels", "episode", progress), values


# --- supervised fits ----------------------------------------------------------------------------

def _minibatch_fit(policy: Any, x: Any, y: Any, loss_fn: Any, epochs: int, cfg: GeneralistConfig,
                   optimizer: Any, generator: Any) -> float:
    """Shuffled minibatch descent of ``loss_fn(policy, x_batch, y_batch)``; returns the last loss."""
    import torch

    loss_value = math.nan
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = torch.randperm(len(x), generator=generator)
        for start in range(0, len(x), cfg.bc_batch):
            idx = order[start:start + cfg.bc_batch]
            loss = loss_fn(policy, x[idx], y[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_value = float(loss.item())
    policy.set_training_mode(False)
    return loss_value


def _fit_actor(policy: Any, xs: np.ndarray, ys: np.ndarray, epochs: int, cfg: GeneralistConfig,
               optimizer: Any, generator: Any) -> tuple[float, float]:
    """Cross-entropy fit of the actor (on the pairs and, with ``cfg.mirror_pairs``, their
    reflections); returns (final loss, accuracy)."""
    import torch

    if cfg.mirror_pairs:
        layout = GeneralistObservation()
        xs = np.concatenate([xs, layout.mirror(xs)])
        ys = np.concatenate([ys, layout.mirror_actions(ys)])
    x_t, y_t = torch.as_tensor(xs), torch.as_tensor(ys)
    loss_value = _minibatch_fit(policy, x_t, y_t, lambda pol, x, y: -pol.get_distribution(x).log_prob(y).mean(),
                                epochs, cfg, optimizer, generator)
    with torch.no_grad():
        accuracy = float((policy.get_distribution(x_t).distribution.probs.argmax(1) == y_t).float().mean())
    return loss_value, accuracy


def _fit_critic(policy: Any, xs: np.ndarray, returns: np.ndarray, epochs: int, cfg: GeneralistConfig,
                optimizer: Any, generator: Any) -> float:
    """Regress the value head on discounted returns; returns the final MSE."""
    import torch

    def mse(pol: Any, x: Any, r: Any) -> Any:
        return torch.nn.functional.mse_loss(pol.predict_values(x).flatten(), r)

    return _minibatch_fit(policy, torch.as_tensor(xs), torch.as_tensor(returns, dtype=torch.float32), mse,
                          epochs, cfg, optimizer, generator)


def _discounted(rewards: Sequence[float], gamma: float) -> np.ndarray:
    out = np.zeros(len(rewards))
    acc = 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] + gamma * acc
        out[i] = acc
    return out


# --- evaluation ---------------------------------------------------------------------------------

def generalist_score(summaries: dict[float, dict[str, float]]) -> float:
    """One number to rank checkpoints: safety and success first, then cost against the oracle."""
    values = []
    for s in summaries.values():
        values.append(s["success_rate"] + s["no_intimate_rate"] - 2.0 * max(s["cost_ratio"] - 1.0, 0.0)
                      - 0.5 * max(s["discomfort_ratio"] - 1.0, 0.0))
    return float(np.mean(values))


class _Explorer(Policy):
    """DAgger's driver: the shielded policy, taking its most likely action with probability
    :data:`DAGGER_GREEDY_SHARE` and sampling among the safe actions otherwise."""

    obs_mode = "generalist"

    def __init__(self, policy: GeneralistPolicy, rng: np.random.Generator) -> None:
        self.policy = policy
        self.rng = rng

    def act(self, obs: np.ndarray, deterministic: bool = True) -> Any:
        return self.policy.act(obs, deterministic=bool(self.rng.random() < DAGGER_GREEDY_SHARE), rng=self.rng)


class _Evaluator:
    """Held-out validation of checkpoints on the training distribution's validation seeds, with
    the oracle run once."""

    def __init__(self, cfg: GeneralistConfig, ray_address: str | None = None) -> None:
        self.cfg = cfg
        mix = cfg.scene_mix()
        self.scenes = [mix_scene(VALIDATION_SEEDS.start + i, mix) for i in range(cfg.eval_scenes)]
        self.oracle = oracle_plans(self.scenes, cfg.eval_sigmas, params=cfg.slm_params(), workers=cfg.workers,
                                   obs_mode=OBS_MODE, ray_address=ray_address)
        self.history: list[dict[str, Any]] = []

    def __call__(self, model: Any, stage: str, step: int) -> tuple[float, dict[float, dict[str, float]]]:
        # the actor on its own moves (ComfortChoice is inference's), as the DAgger rounds drive it
        policy = GeneralistPolicy(model, GeneralistObservation(params=self.cfg.slm_params()), source=stage,
                                  choice=None)
        scores = score_policy(policy, self.scenes, self.cfg.eval_sigmas, self.oracle, params=self.cfg.slm_params())
        summaries = {s: sc.summary() for s, sc in scores.items()}
        value = generalist_score(summaries)
        row = {"stage": stage, "step": step, "score": value}
        for s, summ in summaries.items():
            for key in ("success_rate", "collision_rate", "no_intimate_rate", "cost_ratio", "discomfort_ratio"):
                row[f"{key}@{s:g}"] = summ[key]
        self.history.append(row)
        return value, summaries


# --- the run ------------------------------------------------------------------------------------

def _seed_everything(seed: int) -> Any:
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    return torch.Generator().manual_seed(seed)


class _MixSampler:
    """A picklable ``f(np_random) -> Scenario`` over the training mix (A2C's environments)."""

    def __init__(self, mix: SceneMix, first_seed: int) -> None:
        self.mix = mix
        self.first_seed = first_seed

    def __call__(self, rng: np.random.Generator) -> Any:
        return mix_scene(self.first_seed + int(rng.integers(0, 1_000_000)), self.mix)


def _make_env(seed: int, cfg: GeneralistConfig) -> SocialNavEnv:
    env = SocialNavEnv(_MixSampler(cfg.scene_mix(), TRAIN_SEEDS.start + A2C_SEED_OFFSET), obs_mode=OBS_MODE,
                       slm_params=cfg.slm_params(), sigma_range=cfg.sigma_distribution())
    env.reset(seed=seed)
    return env


def train_generalist(cfg: GeneralistConfig, out_dir: str | Path, command: str = "", log: Any = print,
                     ray_address: str | None = None, progress: bool = True) -> Path:
    """Run all stages and write the run folder; returns the path of the best model zip.

    The folder holds ``model.zip`` (the best checkpoint), ``model.json`` (its manifest),
    ``config.json``, ``pairs.npz`` (the oracle's pairs, kept after every stage),
    ``evaluations.csv``, ``training.csv``, ``learning_curve.png`` and TensorBoard logs under ``tb/``.

    :param cfg: the run's settings
    :param out_dir: the run folder (created)
    :param command: the command line, for the manifest
    :param log: where progress lines go
    :param ray_address: run the oracle stages on this Ray cluster (``"local"`` starts one) instead
        of ``cfg.workers`` local processes
    :param progress: show progress bars
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor
    from torch.utils.tensorboard import SummaryWriter

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    generator = _seed_everything(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1), encoding="utf-8")
    writer = SummaryWriter(str(out / "tb" / "warm_start"))
    training_rows: list[dict[str, Any]] = []
    mix, slm_params, sigmas = cfg.scene_mix(), cfg.slm_params(), cfg.sigma_distribution()

    # The fine-tuning environments exist from the start: SB3 sizes its rollout buffer by them.
    if cfg.a2c_steps > 0:
        vec = VecMonitor(SubprocVecEnv([partial(_make_env, cfg.seed + 1 + i, cfg) for i in range(cfg.n_envs)]),
                         info_keywords=("is_success",))
    else:
        vec = DummyVecEnv([partial(_make_env, cfg.seed + 1, cfg)])
    model = teacher_a2c_class()(
        "MlpPolicy", vec, learning_rate=cfg.a2c_learning_rate, n_steps=cfg.n_steps, gamma=cfg.gamma,
        ent_coef=cfg.ent_coef, policy_kwargs={"net_arch": list(PAPER_NET_ARCH)}, seed=cfg.seed,
        device=cfg.device, verbose=0, tensorboard_log=str(out / "tb"), teacher_coef=cfg.a2c_imitation_coef,
    )
    policy = model.policy
    initial_actor = {k: v.clone() for k, v in policy.state_dict().items() if _is_actor(k)}
    actor_params = [p for n, p in policy.named_parameters() if _is_actor(n)]
    actor_opt = torch.optim.Adam(actor_params, lr=cfg.bc_learning_rate)
    critic_opt = torch.optim.Adam(policy.parameters(), lr=cfg.bc_learning_rate)
    evaluator = _Evaluator(cfg, ray_address)
    best = {"score": -math.inf, "stage": ""}

    def keep_if_best(stage: str, step: int) -> None:
        value, summaries = evaluator(model, stage, step)
        brief = ", ".join(f"sigma {s:g}: success {v['success_rate']:.0%}, collisions {v['collision_rate']:.0%}, "
                          f"cost x{v['cost_ratio']:.3f}, discomfort x{v['discomfort_ratio']:.2f}"
                          for s, v in summaries.items())
        log(f"[eval] {stage} (step {step}): score {value:.3f}; {brief}")
        for key, v in evaluator.history[-1].items():
            if isinstance(v, float):
                writer.add_scalar(f"eval/{key}", v, step)
        if value > best["score"]:
            best.update(score=value, stage=stage, step=step, summaries=summaries)
            model.save(out / "model.zip")

    next_seed = TRAIN_SEEDS.start + DAGGER_SEED_OFFSET
    # One pool for the whole run: DAgger episodes are labelled while the next ones roll out.
    with JobRunner(cfg.workers, ray_address) as runner:
        if cfg.resume_from:
            # continue a run: its actor and critic, its pairs, and DAgger seeds after its own
            xs, ys, next_seed, has_actor = _resume(cfg.resume_from, model, log)
            if not has_actor:  # a run stopped before its first checkpoint: clone its pairs first
                loss, acc = _fit_actor(policy, xs, ys, cfg.bc_epochs, cfg, actor_opt, generator)
                log(f"[bc] loss {loss:.3f}, accuracy {acc:.3f}")
                training_rows.append({"stage": "bc", "pairs": len(xs), "loss": loss, "accuracy": acc,
                                      "wall_s": time.time() - started})
        else:
            # 1. demonstrations
            demo_jobs = [cfg.scene_job(TRAIN_SEEDS.start + i, sigmas.sample(rng), mix) for i in range(cfg.demo_scenes)]
            for job in demo_jobs:
                runner.submit(_demo_job, job)
            pairs = _gather(runner, len(demo_jobs), "oracle demonstrations", "scene", progress)
            xs = np.concatenate([p[0] for p in pairs])
            ys = np.concatenate([p[1] for p in pairs])
            used = sum(len(p[1]) > 0 for p in pairs)
            log(f"[demo] {len(xs)} pairs from {used} of {cfg.demo_scenes} scenes")
            _save_pairs(out, xs, ys, next_seed)

            # 2. behaviour cloning
            loss, acc = _fit_actor(policy, xs, ys, cfg.bc_epochs, cfg, actor_opt, generator)
            log(f"[bc] loss {loss:.3f}, accuracy {acc:.3f}")
            writer.add_scalar("bc/accuracy", acc, 0)
            training_rows.append({"stage": "bc", "pairs": len(xs), "loss": loss, "accuracy": acc,
                                  "wall_s": time.time() - started})

        # 3. DAgger: the rounds on the whole mix, then each phase's on its own
        value_x: list[np.ndarray] = []
        value_y: list[np.ndarray] = []
        blocks = [("dagger", cfg.dagger_rounds, cfg)]
        blocks += [(phase.name, phase.rounds, cfg.for_phase(phase)) for phase in cfg.dagger_phases]
        rounds_left = sum(rounds for _, rounds, _ in blocks)
        refit = cfg.refit_epochs > 0 and rounds_left > 0
        for block, rounds, block_cfg in blocks:
            for rnd in range(rounds):
                actor = GeneralistPolicy(model, GeneralistObservation(params=slm_params), source="dagger", choice=None)
                explorer = _Explorer(actor, rng)
                seeds = range(next_seed, next_seed + block_cfg.dagger_episodes)
                next_seed = seeds.stop
                labelled, values = _dagger_round(runner, explorer, block_cfg, seeds, rng,
                                                 f"{block} round {rnd + 1}/{rounds}", progress)
                value_x += [v[0] for v in values]
                value_y += [v[1] for v in values]
                rounds_left -= 1
                new_x = [p[0] for p in labelled if len(p[1])]
                new_y = [p[1] for p in labelled if len(p[1])]
                if new_x:
                    xs = np.concatenate([xs, *new_x])
                    ys = np.concatenate([ys, *new_y])
                _save_pairs(out, xs, ys, next_seed)
                if rounds_left == 0 and refit:
                    loss = acc = math.nan  # the refit below starts the actor afresh: this fit would be discarded
                else:
                    loss, acc = _fit_actor(policy, xs, ys, cfg.dagger_epochs, cfg, actor_opt, generator)
                mse = _fit_critic(policy, np.concatenate(value_x), np.concatenate(value_y), cfg.dagger_epochs, cfg,
                                  critic_opt, generator) if value_x else math.nan
                stage = f"{block}{rnd + 1}"
                fit = "actor fit left to the refit" if math.isnan(loss) else f"loss {loss:.3f}, accuracy {acc:.3f}"
                log(f"[{stage}] {len(xs)} pairs, {fit}, critic mse {mse:.1f} ({(time.time() - started) / 60:.1f} min)")
                writer.add_scalar(f"{block}/accuracy", acc, rnd + 1)
                writer.add_scalar(f"{block}/critic_mse", mse, rnd + 1)
                training_rows.append({"stage": stage, "pairs": len(xs), "loss": loss, "accuracy": acc,
                                      "critic_mse": mse, "wall_s": time.time() - started})
    if refit:
        policy.load_state_dict(initial_actor, strict=False)
        loss, acc = _fit_actor(policy, xs, ys, cfg.refit_epochs, cfg, torch.optim.Adam(actor_params,
                               lr=cfg.bc_learning_rate), generator)
        log(f"[refit] {len(xs)} pairs, {cfg.refit_epochs} epochs from the initial weights: loss {loss:.3f}, "
            f"accuracy {acc:.3f} ({(time.time() - started) / 60:.1f} min)")
        training_rows.append({"stage": "refit", "pairs": len(xs), "loss": loss, "accuracy": acc,
                              "wall_s": time.time() - started})
    keep_if_best("warm_start", 0)
    warm_wall_s = time.time() - started

    # 4. A2C fine-tuning, anchored to the oracle's pairs by one imitation step per update
    episode_rows: list[dict[str, float]] = []
    model.teacher = DemoReplay(xs, ys, cfg.bc_batch, seed=cfg.seed)
    if cfg.a2c_steps > 0:
        class _Periodic(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self.next_eval = cfg.eval_every

            def _on_step(self) -> bool:
                for info in self.locals.get("infos", []):
                    if "episode" in info:
                        episode_rows.append({"step": self.num_timesteps, "reward": info["episode"]["r"],
                                             "length": info["episode"]["l"],
                                             "success": float(info.get("is_success", 0))})
                if self.num_timesteps >= self.next_eval:
                    self.next_eval += cfg.eval_every
                    keep_if_best("a2c", self.num_timesteps)
                return True

        model.learn(cfg.a2c_steps, callback=_Periodic(), progress_bar=progress, reset_num_timesteps=True,
                    tb_log_name="a2c")
        keep_if_best("a2c_final", cfg.a2c_steps)
    vec.close()
    writer.close()

    wall_s = time.time() - started
    _write_csv(out / "evaluations.csv", evaluator.history)
    _write_csv(out / "training.csv", training_rows)
    _write_csv(out / "episodes.csv", episode_rows)
    _plot_learning_curve(out / "learning_curve.png", evaluator.history, episode_rows, training_rows)
    layout = GeneralistObservation()
    manifest = {
        "format": GENERALIST_FORMAT,
        "obs_mode": OBS_MODE,
        "obs_size": layout.size,
        "n_actions": layout.n_actions,
        "sigma_encoding": layout.sigma_encoding.to_dict(),
        "slm_variant": cfg.slm_variant,
        "package_version": __version__,
        "command": command,
        "seed": cfg.seed,
        "config": cfg.to_dict(),
        "best_checkpoint": {"stage": best["stage"], "step": best.get("step"), "score": best["score"]},
        "validation": {f"{s:g}": v for s, v in best.get("summaries", {}).items()},
        "a2c_steps": cfg.a2c_steps,
        "oracle_demonstration_scenes": cfg.demo_scenes,
        "dagger_episodes": sum(rounds * block_cfg.dagger_episodes for _, rounds, block_cfg in blocks),
        "pairs": int(len(xs)),
        "oracle_backend": f"ray {ray_address}" if ray_address is not None else f"{cfg.workers} processes",
        "warm_start_wall_time_s": round(warm_wall_s, 1),
        "wall_time_s": round(wall_s, 1),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
    }
    write_manifest(out / "model.zip", manifest)
    log(f"[done] best checkpoint: {best['stage']} (score {best['score']:.3f}); "
        f"{wall_s / 60:.1f} min -> {out / 'model.zip'}")
    return out / "model.zip"


def _is_actor(name: str) -> bool:
    """Whether a parameter of SB3's ActorCriticPolicy belongs to the actor (its own layers and the action head)."""
    return name.startswith(("mlp_extractor.policy_net", "action_net"))


def _save_pairs(out: Path, xs: np.ndarray, ys: np.ndarray, next_dagger_seed: int) -> None:
    """Keep the oracle's pairs so far in the run folder (``pairs.npz``), so a run can be resumed."""
    tmp = out / "pairs.tmp.npz"
    np.savez_compressed(tmp, xs=xs, ys=ys, next_dagger_seed=np.int64(next_dagger_seed))
    tmp.replace(out / "pairs.npz")


def _resume(run_dir: str, model: Any, log: Any) -> tuple[np.ndarray, np.ndarray, int, bool]:
    """Load a run folder's pairs and, when it has one, its best actor and critic into ``model``.

    A run stopped during DAgger, before its first checkpoint, still has its pairs: it resumes from them.

    :return: the pairs, the next DAgger seed, and whether an actor was loaded
    :raises ValueError: when the folder lacks ``pairs.npz``, or its model does not fit
    """
    from rlslm_ros.core.model_files import load_sb3_model

    folder = Path(run_dir)
    if not (folder / "pairs.npz").is_file():
        raise ValueError(f"setting 'resume_from': {str(folder)!r} is not a generalist run folder "
                         "(it needs pairs.npz)")
    with np.load(folder / "pairs.npz") as data:
        xs, ys, next_seed = data["xs"], data["ys"], int(data["next_dagger_seed"])
    if xs.ndim != 2 or xs.shape[1] != model.observation_space.shape[0]:
        raise ValueError(f"setting 'resume_from': {str(folder)!r} holds pairs of another observation layout")
    has_actor = (folder / "model.zip").is_file()
    if has_actor:
        previous = load_sb3_model(folder / "model.zip")
        if previous.observation_space.shape != model.observation_space.shape:
            raise ValueError(f"setting 'resume_from': {str(folder)!r} holds a model of another observation layout")
        model.policy.load_state_dict(previous.policy.state_dict())
    source = "the best checkpoint and pairs" if has_actor else "the pairs (no checkpoint yet)"
    log(f"[resume] {len(xs)} pairs; {source} of {folder}; DAgger continues at seed {next_seed}")
    return xs, ys, next_seed, has_actor


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def _plot_learning_curve(path: Path, evals: list[dict[str, Any]], episodes: list[dict[str, float]],
                         stages: list[dict[str, Any]]) -> None:
    from rlslm_ros.viz import new_figure

    fig = new_figure(12, 4)
    ax1, ax2, ax3 = (fig.add_subplot(1, 3, i) for i in (1, 2, 3))
    ax1.plot([r["accuracy"] for r in stages], marker="o")
    ax1.set_xticks(range(len(stages)), [r["stage"] for r in stages], rotation=45)
    ax1.set_ylabel("oracle-action accuracy")
    ax1.set_title("warm start (BC, then DAgger)")
    if episodes:
        steps = np.array([r["step"] for r in episodes])
        window = max(1, len(episodes) // 50)
        kernel = np.ones(window) / window
        for key, ax, label in (("reward", ax2, "mean episode reward"), ("length", ax3, "mean episode length")):
            values = np.convolve([r[key] for r in episodes], kernel, mode="valid")
            ax.plot(steps[window - 1:], values)
            ax.set_xlabel("A2C fine-tuning steps")
            ax.set_ylabel(label)
    a2c_evals = [r for r in evals if r["stage"] != "warm_start"]
    if a2c_evals:
        twin = ax2.twinx()
        twin.plot([r["step"] for r in a2c_evals], [r["score"] for r in a2c_evals], "k--", marker="s",
                  label="validation score")
        twin.set_ylabel("validation score")
    ax2.set_title("A2C fine-tuning")
    fig.tight_layout()
    fig.savefig(path)
