"""Run one episode of a policy in :class:`SocialNavEnv` and report its path (ROS-free).

A *policy* is any callable ``policy(obs, env) -> action``. Named policies live in
:data:`POLICIES`; each entry is a factory ``factory(env, **options) -> policy``. ``"model"``
loads a Stable-Baselines3 ``.zip``; later issues register baselines with
:func:`register_policy`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from rlslm_ros.core.env import SocialNavEnv
from rlslm_ros.core.paths import smooth_path

__all__ = [
    "Policy",
    "PolicyFactory",
    "POLICIES",
    "register_policy",
    "make_policy",
    "RolloutResult",
    "rollout",
    "load_sb3_model",
    "write_rollout_json",
    "is_generalist_model",
]

Policy = Callable[[np.ndarray, SocialNavEnv], int]
PolicyFactory = Callable[..., Policy]


@dataclass(frozen=True)
class RolloutResult:
    """One evaluated episode.

    :param success: the goal was reached
    :param reason: ``goal``, ``out_of_bounds`` or ``step_limit``
    :param steps: steps taken
    :param path: visited positions (m), shape (steps + 1, 2), from the start
    :param smoothed: the path after the paper's Gaussian smoothing (m), same shape
    :param total_reward: undiscounted episode return
    :param reward_terms: per-term sums: progress, energy, social, terminal
    """

    success: bool
    reason: str
    steps: int
    path: np.ndarray
    smoothed: np.ndarray
    total_reward: float
    reward_terms: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON form: ``{"success", "reason", "steps", "path", "smoothed", ...}``."""
        return {
            "success": self.success,
            "reason": self.reason,
            "steps": self.steps,
            "path": self.path.tolist(),
            "smoothed": self.smoothed.tolist(),
            "total_reward": self.total_reward,
            "reward_terms": self.reward_terms,
        }


def rollout(env: SocialNavEnv, policy: Policy, seed: int | None = None, options: dict | None = None) -> RolloutResult:
    """Run ``policy`` for one episode, until termination or truncation.

    :param env: the environment (reset here)
    :param policy: ``policy(obs, env) -> action``
    :param seed: passed to ``env.reset``
    :param options: passed to ``env.reset`` (e.g. ``{"scenario": ...}``)
    """
    obs, _ = env.reset(seed=seed, options=options)
    terms = {"progress": 0.0, "energy": 0.0, "social": 0.0, "terminal": 0.0}
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, env))
        total += float(reward)
        for key in terms:
            terms[key] += float(info[key])
        if terminated or truncated:
            break
    path = env.path
    return RolloutResult(
        success=info["reason"] == "goal",
        reason=str(info["reason"]),
        steps=env.steps,
        path=path,
        smoothed=smooth_path(path, env.task.smoothing_sigma_samples),
        total_reward=total,
        reward_terms=terms,
    )


def write_rollout_json(result: RolloutResult, out: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """Write a rollout as JSON (creating parent folders)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    body = result.to_dict()
    body.update(extra or {})
    out.write_text(json.dumps(body, indent=1), encoding="utf-8")
    return out


def load_sb3_model(path: str | Path, device: str = "cpu") -> Any:
    """Load a Stable-Baselines3 A2C model zip with a one-line error for a bad file.

    :raises FileNotFoundError: when the file does not exist
    :raises ValueError: when it is not a readable SB3 A2C model (a ``ModelFileError``: truncated,
        not a zip, not SB3, another algorithm, or a member SB3 cannot read)
    """
    from rlslm_ros.core.generalist_policy import ModelFileError, check_model_zip, one_line

    path = Path(path)
    check_model_zip(path)
    from stable_baselines3 import A2C  # heavy import, only when a model is used

    try:
        return A2C.load(path, device=device)
    except Exception as exc:  # SB3 and torch raise many kinds for a corrupt member
        raise ModelFileError(f"model file {str(path)!r} could not be loaded: {one_line(exc)}") from None


def _model_policy(env: SocialNavEnv, model: str | Path | Any = None, deterministic: bool = True, **_: Any) -> Policy:
    """A policy from an SB3 model (a loaded model, or the path of its zip)."""
    from rlslm_ros.core.features import GeneralistObservation
    from rlslm_ros.core.generalist_policy import ModelFileError, manifest_path, read_manifest

    if model is None:
        raise ValueError("policy 'model' needs a model file (--model)")
    source = str(model) if isinstance(model, (str, Path)) else "<model>"
    loaded = load_sb3_model(model) if isinstance(model, (str, Path)) else model
    expected = env.observation_space.shape
    got = loaded.observation_space.shape
    if got != expected:
        hint = "a different number of persons or observation mode"
        if got == (GeneralistObservation().size,):
            manifest = str(manifest_path(source))
            found = read_manifest(source) if isinstance(model, (str, Path)) else {}
            hint = (f"the generalist's size: its manifest {manifest!r} has format {found.get('format')!r}" if found
                    else f"the generalist's size: a generalist model needs its manifest {manifest!r}")
        raise ModelFileError(
            f"model file {source!r} expects observations of shape {got}, but this scenario's environment "
            f"gives {expected} ({hint})"
        )
    n_actions = getattr(env.action_space, "n", None)
    if getattr(loaded.action_space, "n", None) != n_actions:
        raise ModelFileError(f"model file {source!r} has {loaded.action_space} actions, expected Discrete({n_actions})")

    def act(obs: np.ndarray, _env: SocialNavEnv) -> int:
        action, _state = loaded.predict(obs, deterministic=deterministic)
        return int(action)

    return act


def _generalist_policy(env: SocialNavEnv, model: str | Path | None = None, deterministic: bool = True,
                       **_: Any) -> Policy:
    """The generalist (default: the bundled model) for an environment in generalist mode."""
    from rlslm_ros.core.generalist_policy import GeneralistPolicy
    from rlslm_ros.core.resources import DEFAULT_MODEL, resource_path

    if env.obs_mode != "generalist":
        raise ValueError("policy 'rlslm' needs an environment with obs_mode='generalist'")
    loaded = GeneralistPolicy.load(model if model is not None else resource_path(DEFAULT_MODEL),
                                   room=env.scenario.room)
    loaded.require_sigma(env.sigma_range[1] if env.sigma_range is not None else env.sigma)

    def act(obs: np.ndarray, _env: SocialNavEnv) -> int:
        return int(loaded.act(obs, deterministic=deterministic))

    return act


def is_generalist_model(path: str | Path | None) -> bool:
    """True for the bundled model (``None``) or a zip whose manifest says it is a generalist."""
    from rlslm_ros.core.generalist_policy import GENERALIST_FORMATS, read_manifest

    return path is None or read_manifest(path).get("format") in GENERALIST_FORMATS


POLICIES: dict[str, PolicyFactory] = {"model": _model_policy, "rlslm": _generalist_policy}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Add a named policy, e.g. a baseline: ``factory(env, **options) -> policy``.

    :raises ValueError: when ``name`` is taken
    """
    if name in POLICIES:
        raise ValueError(f"policy {name!r} is already registered")
    POLICIES[name] = factory


def make_policy(name: str, env: SocialNavEnv, **options: Any) -> Policy:
    """Build the policy called ``name`` for ``env``.

    :raises ValueError: on an unknown name
    """
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; expected one of {sorted(POLICIES)}")
    return POLICIES[name](env, **options)
