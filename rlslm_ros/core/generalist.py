"""The trained generalist A2C actor as an acting policy, with a safety shield.

The actor sees :class:`rlslm_ros.core.features.GeneralistObservation` and picks a heading
relative to the goal direction. Before the choice, the shield removes every move that touches
the map or passes within ``intimate_m`` (0.65 m, centre to centre) of a person. If no move is
left, it takes the one with the most clearance. That is a hard safety rule on top of the learned
preference, not a replacement for it: the actor still ranks the remaining moves.

Among walking persons it looks further (:class:`WalkerShield`): it keeps the moves after which
the robot still has a way on, both for the next step and for a next move held over
``hold_steps`` steps, and first of all those that also leave faster walkers more room (their
paths are guesses, and a guess goes wrong farther at speed). When no move keeps a way on, it
keeps the ones that come nearest to it. With only standing persons in view the shield is the
plain one above, so the static scenes' paths do not depend on it.

:class:`GeneralistPolicy` is a :class:`rlslm_ros.core.policy.Policy` for a
``SocialNavEnv(obs_mode="generalist")``; :meth:`GeneralistPolicy.action_probs` is for
inspection and tests. :meth:`GeneralistPolicy.load` checks the model file
(:mod:`rlslm_ros.core.model_files`), its manifest (format, observation size, sigma encoding,
SLM variant) and its saved spaces before torch loads anything.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rlslm_ros.core.features import (
    INTIMATE_M,
    LEGACY_SIGMA_ENCODING,
    SHIELD_M,
    GeneralistObservation,
    SigmaEncoding,
    StaticGeneralistObservation,
)
from rlslm_ros.core.model_files import (
    GENERALIST_FORMAT,
    GENERALIST_FORMATS,
    LEGACY_GENERALIST_FORMAT,
    ModelFileError,
    check_model_zip,
    load_sb3_model,
    read_manifest,
)
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.policy import Policy

__all__ = ["GeneralistPolicy", "PolicyLoadError", "WalkerShield", "load_policy"]


@dataclass(frozen=True)
class WalkerShield:
    """How far the shield looks ahead among walking persons (constant-velocity predictions).

    :param margin_s: extra distance (m) per m/s of a walker's speed on the preferred moves: at
        0.15 s a 1 m/s walker is kept 0.8 m away centre to centre, a 0.2 m gap between two 0.3 m
        discs (CrowdNav's discomfort distance)
    :param hold_steps: a way on must also hold with the next move kept for this many steps
    :param hold_margin_s: the held move's further distance (m) per m/s of speed
    :param near_best_m: where no move keeps a way on, the moves within this (m) of the best
        lookahead slack stay allowed
    :param walking_mps: a listed person faster than this (m/s) counts as walking
    """

    margin_s: float = 0.15
    hold_steps: int = 3
    hold_margin_s: float = 0.2
    near_best_m: float = 0.05
    walking_mps: float = 0.05

    def __post_init__(self) -> None:
        for name in ("margin_s", "hold_margin_s", "near_best_m", "walking_mps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"WalkerShield.{name} must be a finite number >= 0, got {value!r}")
        if int(self.hold_steps) != self.hold_steps or self.hold_steps < 1:
            raise ValueError(f"WalkerShield.hold_steps must be an integer >= 1, got {self.hold_steps!r}")


def _check_spaces(
    source: str, obs_shape: tuple[int, ...], n_actions: int | None, action_space: str,
    observation: Any,
) -> None:
    """Refuse a model whose observation shape or discrete action count is not the layout's."""
    expected = (observation.size,)
    if tuple(obs_shape) != expected:
        raise ModelFileError(
            f"model file {source!r} expects observations of shape {tuple(obs_shape)}, but the generalist observation "
            f"has shape {expected}; it was trained for another observation mode or version"
        )
    if n_actions != observation.n_actions:
        raise ModelFileError(
            f"model file {source!r} has {action_space} actions, "
            f"expected Discrete({observation.n_actions}) of the generalist layout"
        )


def _manifest_sigma_encoding(path: Path, manifest: dict[str, Any]) -> SigmaEncoding:
    """The sigma encoding a manifest records (format 1: the legacy sigma / 2; no manifest: the current)."""
    if not manifest:
        return SigmaEncoding()
    if manifest.get("format") == LEGACY_GENERALIST_FORMAT:
        return LEGACY_SIGMA_ENCODING
    recorded = manifest.get("sigma_encoding")
    try:
        return SigmaEncoding(str(recorded["kind"]), float(recorded["max_sigma"]))
    except (TypeError, KeyError, ValueError) as exc:
        raise ModelFileError(f"model file {str(path)!r}: its manifest's sigma_encoding {recorded!r} is not "
                             "{'kind': 'log1p' or 'linear', 'max_sigma': number}") from exc


class GeneralistPolicy(Policy):
    """A trained generalist actor with the shield.

    :param model: a Stable-Baselines3 A2C model whose spaces are the layout's
    :param observation: the layout the model was trained with: a
        :class:`~rlslm_ros.core.features.GeneralistObservation` (model format 3) or a
        :class:`~rlslm_ros.core.features.StaticGeneralistObservation` (formats 1 and 2)
    :param shield: whether to mask moves that touch the map or come within ``intimate_m`` of a person
    :param intimate_m: the shield's distance (m); None: the layout's (0.65 m for the current one,
        the intimate zone 0.45 m for the first)
    :param source: the model file, for messages
    :param sigma_encoding: the sigma encoding the model was trained with. Observations always
        come in ``observation``'s encoding (the current one, as environments build them); for a
        model trained with another, :meth:`act` re-encodes the sigma feature before the actor.
    :param walkers: the shield's lookahead among walking persons; None: the one-step lookahead only
    """

    def __init__(
        self,
        model: Any,
        observation: GeneralistObservation | StaticGeneralistObservation = GeneralistObservation(),
        shield: bool = True,
        intimate_m: float | None = None,
        source: str = "<model>",
        sigma_encoding: SigmaEncoding | None = None,
        walkers: WalkerShield | None = WalkerShield(),
    ) -> None:
        _check_spaces(source, tuple(model.observation_space.shape or ()), getattr(model.action_space, "n", None),
                      str(model.action_space), observation)
        self.model = model
        self.observation = observation
        self.shield = shield
        default_shield = SHIELD_M if isinstance(observation, GeneralistObservation) else INTIMATE_M
        self.intimate_m = default_shield if intimate_m is None else float(intimate_m)
        self.source = source
        self.sigma_encoding = sigma_encoding if sigma_encoding is not None else observation.sigma_encoding
        self.walkers = walkers

    @property
    def obs_mode(self) -> str:  # type: ignore[override]
        """The environment observation mode the model reads."""
        return self.observation.obs_mode

    @property
    def slm_params(self) -> SLMParams:
        """The SLM variant the model's probes use (its environment must pay the same)."""
        return self.observation.params

    @property
    def max_sigma(self) -> float:
        """The largest sigma the model was trained on; larger values act as this one."""
        return self.sigma_encoding.max_sigma

    def _model_input(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` with its sigma feature in the model's own encoding."""
        ours = self.observation.sigma_encoding
        if self.sigma_encoding == ours:
            return obs
        out = np.array(obs, dtype=np.float32, copy=True)
        i = self.observation.sigma_index
        out[..., i] = self.sigma_encoding.encode(ours.decode(out[..., i]))
        return out

    def require_sigma(self, sigma: float) -> None:
        """Refuse a sigma above the one the model was trained on.

        :raises ValueError: naming the model and its range
        """
        if sigma > self.max_sigma:
            raise ValueError(f"sigma {sigma:g} is above the {self.max_sigma:g} "
                             f"that model {self.source!r} was trained on")

    @classmethod
    def load(cls, path: str | Path, shield: bool = True, device: str = "cpu",
             walkers: WalkerShield | None = WalkerShield()) -> GeneralistPolicy:
        """Load a generalist model zip, refusing anything else with a one-line error.

        The file, its manifest (when present) and the zip's saved spaces are checked before
        torch loads anything, so a foreign file is refused quickly. The manifest's format names
        the layout (format 3: the current one; 1 and 2: the first, static one); without a
        manifest the saved observation size does.

        :raises FileNotFoundError: when the file does not exist
        :raises ModelFileError: when it is truncated, foreign, or of another observation layout
        """
        path = Path(path)
        info = check_model_zip(path)
        manifest = read_manifest(path)
        if manifest and manifest.get("format") not in GENERALIST_FORMATS:
            raise ModelFileError(
                f"model file {str(path)!r}: manifest format {manifest.get('format')!r} is not one of "
                f"{', '.join(repr(f) for f in GENERALIST_FORMATS)}"
            )
        if manifest:
            static = manifest.get("format") != GENERALIST_FORMAT
        else:
            static = info.obs_shape == (StaticGeneralistObservation().size,)
        observation: Any = StaticGeneralistObservation() if static else GeneralistObservation()
        if manifest and manifest.get("obs_size") != observation.size:
            raise ModelFileError(
                f"model file {str(path)!r}: its manifest says obs_size {manifest.get('obs_size')!r}, but this "
                f"version's layout for format {manifest.get('format')!r} has {observation.size} values; retrain it"
            )
        if info.obs_shape is not None:
            _check_spaces(str(path), info.obs_shape, info.n_actions, info.action_space, observation)
        sigma_encoding = _manifest_sigma_encoding(path, manifest)
        # An ablation model probes the field of the SLM variant it was trained under.
        variant = (manifest or {}).get("slm_variant", "full")
        try:
            observation = dataclasses.replace(observation, params=SLMParams.variant(variant))
        except (ValueError, TypeError, AttributeError) as exc:
            raise ModelFileError(
                f"model file {str(path)!r}: its manifest names SLM variant {variant!r}: {exc}") from exc
        return cls(load_sb3_model(path, device), observation, shield=shield, source=str(path),
                   sigma_encoding=sigma_encoding, walkers=walkers)

    def reset(self, env: Any) -> None:
        """Check that ``env`` is a generalist-mode environment this model can serve.

        :raises ValueError: for another observation mode, another SLM variant, or a sigma (or
            sigma range) above the model's
        """
        base = getattr(env, "unwrapped", env)
        if getattr(base, "obs_mode", self.obs_mode) != self.obs_mode:
            raise ValueError(f"generalist model {self.source!r} needs an environment with obs_mode={self.obs_mode!r}, "
                             f"got {base.obs_mode!r}")
        if getattr(base, "slm_params", self.slm_params) != self.slm_params:
            raise ValueError(f"generalist model {self.source!r} was trained under another SLM variant than its "
                             "environment's")
        sigma_range = getattr(base, "sigma_range", None)
        self.require_sigma(sigma_range[1] if sigma_range is not None else getattr(base, "sigma", 0.0))

    @property
    def task(self) -> TaskParams:
        """Task constants (step length, headings) of the observation."""
        return self.observation.task

    def action_probs(self, obs: np.ndarray) -> np.ndarray:
        """The actor's probabilities over the layout's actions, shape (..., n_actions)."""
        import torch

        batch = np.asarray(obs, dtype=np.float32)
        single = batch.ndim == 1
        tensor = torch.as_tensor(batch.reshape(-1, batch.shape[-1]))
        with torch.no_grad():
            probs = self.model.policy.get_distribution(tensor).distribution.probs.cpu().numpy()
        return probs[0] if single else probs

    def _walking(self, obs: np.ndarray) -> np.ndarray:
        """Which observations (batch,) list a walking person (always False without ``walkers``)."""
        slack = getattr(self.observation, "walker_slack_m", None)
        if self.walkers is None or slack is None:
            return np.zeros(np.atleast_2d(obs).shape[0], dtype=bool)
        present, _, vel = self.observation.listed_persons(np.atleast_2d(obs))
        return np.any(present & (np.linalg.norm(vel, axis=-1) > self.walkers.walking_mps), axis=-1)

    def _walker_moves(self, obs: np.ndarray, safe: np.ndarray) -> np.ndarray:
        """The safe moves the walker lookahead keeps, (batch, n_actions): the first non-empty of
        those that leave the walkers their margins and a way on, those that keep a way on without
        the step margin (the held move keeps its own), and those nearest to keeping one; all
        False where nothing is safe (the fallback decides)."""
        w = self.walkers
        assert w is not None
        o = np.atleast_2d(obs)
        first, ahead = self.observation.walker_slack_m(o, self.intimate_m, w.margin_s, w.hold_steps,
                                                       w.hold_margin_s)
        _, plain = self.observation.walker_slack_m(o, self.intimate_m, 0.0, w.hold_steps, w.hold_margin_s)
        best = np.max(np.where(safe, plain, -np.inf), axis=1, keepdims=True)
        tiers = (safe & (first >= 0) & (ahead >= 0), safe & (plain >= 0), safe & (plain >= best - w.near_best_m))
        allowed = safe
        for tier in reversed(tiers):
            allowed = np.where(tier.any(axis=1, keepdims=True), tier, allowed)
        return allowed

    def act(self, obs: np.ndarray, deterministic: bool = True, rng: np.random.Generator | None = None) -> Any:
        """Relative action(s) for observation(s), after the shield.

        :param obs: shape (size,) or (batch, size)
        :param deterministic: take the most probable safe action, else sample among safe ones
        :param rng: generator for sampling (default: a fresh one)
        :return: int array of shape () or (batch,)
        """
        obs = np.asarray(obs, dtype=np.float32)
        probs = np.atleast_2d(self.action_probs(self._model_input(obs)))
        wanted = probs.argmax(axis=1)
        if self.shield:
            safe = np.atleast_2d(self.observation.safe_mask(obs, self.intimate_m))
            lookahead = getattr(self.observation, "recoverable_mask", None)
            if lookahead is not None:
                # prefer moves from which the walking persons still leave a way on
                ahead = safe & np.atleast_2d(lookahead(obs, self.intimate_m))
                allowed = np.where(ahead.any(axis=1, keepdims=True), ahead, safe)
                walking = self._walking(obs)
                if walking.any():
                    allowed = np.where(walking[:, None], self._walker_moves(obs, safe), allowed)
                safe = allowed
            score = np.atleast_2d(self.observation.fallback_scores(obs))
            none_safe = ~safe.any(axis=1)
            # Where every move is unsafe, the one with the most person clearance off the map is taken.
            safe[none_safe] = score[none_safe] >= score[none_safe].max(axis=1, keepdims=True)
            masked = np.where(safe, probs + 1e-12, 0.0)
            masked /= masked.sum(axis=1, keepdims=True)
        else:
            safe, masked = np.ones_like(probs, dtype=bool), probs
        if deterministic:
            actions = masked.argmax(axis=1)
            similar = getattr(self.observation, "similarity", None)
            blocked = ~safe[np.arange(len(wanted)), wanted]
            if similar is not None and blocked.any():
                # The actor's choice is unsafe: take the safe move nearest to what it wanted (its
                # probabilities spread over alike moves), not whatever safe move it rated next.
                near = probs @ similar()
                actions = np.where(blocked, np.where(safe, near, -np.inf).argmax(axis=1), actions)
        else:
            rng = rng or np.random.default_rng()
            actions = np.array([rng.choice(len(p), p=p) for p in masked])
        return actions[0] if obs.ndim == 1 else actions


# A model file that exists but cannot be used (one-line message naming the file).
PolicyLoadError = ModelFileError


def load_policy(model_path: str | Path) -> GeneralistPolicy:
    """Open a trained generalist model file as an acting policy (for :class:`~rlslm_ros.core.policy.StepPolicy`).

    :param model_path: a generalist Stable-Baselines3 A2C zip (``rlslm-train --generalist``)
    :raises FileNotFoundError: when the file does not exist
    :raises PolicyLoadError: when it is a directory or empty, truncated, not a zip, corrupt, not a
        Stable-Baselines3 model, a model of another algorithm (PPO, DQN, ...), its manifest is of
        another format or observation size, or the model has another observation shape or action
        count (e.g. a per-scenario paper-mode model); the one-line message names the file and
        the problem (:mod:`rlslm_ros.core.model_files`)
    """
    return GeneralistPolicy.load(model_path)
