"""Every benchmarked method as a named policy: ``run_method(name, scenario, sigma, ...)``.

Each method produces the *driven lattice path*: the positions a :class:`SocialNavEnv` agent
visits moving in l = 0.45 m steps along its 20 headings, so every method is scored like with
like (issue 6).

- ``straight``, ``nbody``, ``companion``, ``socialforce``: the baseline planner's path,
  driven in the environment by :class:`rlslm_ros.baselines.PathFollowerPolicy`;
- ``oracle``: the SLM-optimal planner's own lattice path (:func:`plan_oracle`);
- ``rlslm``: a generalist model (:class:`GeneralistPolicy`, default the bundled
  ``models/rlslm_generalist.zip``) in a generalist-mode environment;
- ``rlslm-per-scenario``: one A2C policy trained on this scenario the paper's way
  (:func:`rlslm_ros.training.train.fit`, preset ``paper`` = 10,000 steps by default), then one
  deterministic episode in a fresh environment.

The environment runs under the SLM variant being studied (its reward is the policy's
objective); the oracle plans for the same objective.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.core.scoring import drive

__all__ = [
    "Episode",
    "MethodOptions",
    "METHODS",
    "BASELINE_METHODS",
    "method_names",
    "run_method",
    "drive",
    "ModelMissingError",
]

BASELINE_METHODS = ("straight", "nbody", "companion", "socialforce")


class ModelMissingError(FileNotFoundError):
    """A method needs a model file that does not exist (reported, never faked)."""


@dataclass(frozen=True)
class MethodOptions:
    """Settings of the learned methods (ignored by the planners).

    :param generalist_model: the ``rlslm`` model zip (None: the bundled generalist; ``""``: none
        exists for this variant, so the job is recorded as not run)
    :param per_scenario_preset: training preset of ``rlslm-per-scenario`` (``paper`` or ``default``)
    :param per_scenario_steps: training budget override (None: the preset's)
    :param seed: training seed of ``rlslm-per-scenario``
    """

    generalist_model: Optional[str] = None
    per_scenario_preset: str = "paper"
    per_scenario_steps: Optional[int] = None
    seed: int = 0


@dataclass
class Episode:
    """One driven episode.

    :param path: visited lattice positions (m), shape (steps + 1, 2), from the start
    :param reason: ``goal``, ``out_of_bounds`` or ``step_limit``
    :param wall_time_s: time the method took (planning or training included)
    :param info: method-specific extras (e.g. the training budget)
    """

    path: np.ndarray
    reason: str
    wall_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


def _baseline(name: str) -> Callable[..., Episode]:
    def run(scenario: Scenario, sigma: float, variant: str, task: TaskParams, options: MethodOptions) -> Episode:
        from rlslm_ros.baselines import PathFollowerPolicy

        env = SocialNavEnv(scenario, sigma=sigma, slm_params=SLMParams.variant(variant), task=task, obs_mode="paper")
        path, reason = drive(env, PathFollowerPolicy.for_env(env, name))
        return Episode(path, reason)

    run.__doc__ = f"The {name} baseline driven in the environment."
    return run


def _oracle(scenario: Scenario, sigma: float, variant: str, task: TaskParams, options: MethodOptions) -> Episode:
    from rlslm_ros.planners.oracle import plan_oracle

    plan = plan_oracle(scenario, sigma=sigma, task=task, params=SLMParams.variant(variant))
    return Episode(plan.path, "goal" if plan.success else "step_limit", info={"oracle_return": plan.return_})


# Loaded generalists, per process (a worker loads each model file once).
_GENERALISTS: dict[str, Any] = {}


def _generalist(path: Optional[str]) -> Any:
    from rlslm_ros.core.generalist_policy import GeneralistPolicy
    from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path

    if path == "":
        raise ModelMissingError("no generalist model was given for this SLM variant (--generalist-models VARIANT=PATH)")
    if path is None:
        try:
            path = str(resource_path(DEFAULT_MODEL))
        except FileNotFoundError as exc:  # the bundled model is not installed (yet)
            raise ModelMissingError(f"the bundled generalist is missing: {exc}") from None
    resolved = str(path)
    if not Path(resolved).is_file():
        raise ModelMissingError(f"generalist model {resolved!r} does not exist")
    if resolved not in _GENERALISTS:
        _GENERALISTS[resolved] = GeneralistPolicy.load(resolved)
    return _GENERALISTS[resolved]


def _rlslm(scenario: Scenario, sigma: float, variant: str, task: TaskParams, options: MethodOptions) -> Episode:
    policy = _generalist(options.generalist_model)
    params = SLMParams.variant(variant)
    if policy.observation.params != params:
        # A model must see the field it was trained on; a wrong --generalist-models mapping is an error.
        raise ValueError(f"generalist model {policy.source!r} was trained under another SLM variant than {variant!r}")
    policy.require_sigma(sigma)
    env = SocialNavEnv(scenario, sigma=sigma, slm_params=params, task=task, obs_mode="generalist")
    path, reason = drive(env, policy)
    return Episode(path, reason, info={"model": policy.source})


def _per_scenario(scenario: Scenario, sigma: float, variant: str, task: TaskParams, options: MethodOptions) -> Episode:
    from rlslm_ros.core.rollout import make_policy, rollout
    from rlslm_ros.training.config import resolve_config
    from rlslm_ros.training.train import fit, make_env

    overrides: dict[str, Any] = {"sigma": sigma, "slm_variant": variant, "seed": options.seed, "device": "cpu"}
    if options.per_scenario_steps is not None:
        overrides["total_timesteps"] = int(options.per_scenario_steps)
    config = resolve_config(options.per_scenario_preset, overrides=overrides)
    model, train_time_s = fit(config, scenario, task)
    env = make_env(config, scenario, task)  # fresh: the evaluation sees no training state
    result = rollout(env, make_policy("model", env, model=model, deterministic=True), seed=config.seed)
    return Episode(result.path, result.reason, info={
        "preset": config.preset, "total_timesteps": config.total_timesteps, "train_time_s": train_time_s,
    })


METHODS: dict[str, Callable[..., Episode]] = {
    **{name: _baseline(name) for name in BASELINE_METHODS},
    "oracle": _oracle,
    "rlslm": _rlslm,
    "rlslm-per-scenario": _per_scenario,
}


def method_names() -> list[str]:
    """The benchmarkable method names, in report order."""
    return list(METHODS)


def run_method(
    name: str,
    scenario: Scenario,
    sigma: float,
    variant: str = "full",
    task: TaskParams = TaskParams(),
    options: MethodOptions = MethodOptions(),
) -> Episode:
    """Run method ``name`` once on ``scenario``.

    :param name: a key of :data:`METHODS`
    :param scenario: the scene
    :param sigma: weight of social discomfort in the reward (and the oracle's cost)
    :param variant: SLM variant of the reward (``full``, ``wo_hrsc``, ``wo_hisc``, ``wo_cac``)
    :param task: step length, headings, step limit
    :param options: settings of the learned methods
    :raises ValueError: on an unknown method name
    :raises ModelMissingError: when ``rlslm`` has no model file
    """
    if name not in METHODS:
        raise ValueError(f"unknown policy {name!r}; expected one of {', '.join(METHODS)}")
    t0 = time.perf_counter()
    episode = METHODS[name](scenario, float(sigma), variant, task, options)
    episode.wall_time_s = time.perf_counter() - t0
    return episode
