"""The trained generalist A2C actor as a step policy, with an intimate-zone shield.

The actor sees :class:`rlslm_ros.core.features.GeneralistObservation` and picks a heading
relative to the goal direction. Before the choice, the shield removes every heading whose step
would pass within ``intimate_m`` (0.45 m) of a person. If no heading is left, it takes the one
with the most clearance. That is a hard safety rule on top of the learned preference, not a
replacement for it: the actor still ranks the remaining headings.

The same object serves three callers:
- :meth:`GeneralistPolicy.predict`, SB3-style, for a ``SocialNavEnv(obs_mode="generalist")``;
- :meth:`GeneralistPolicy.next_yaw`, the :class:`rlslm_ros.core.policy.StepPolicy` interface
  that ``policy_node`` calls;
- :meth:`GeneralistPolicy.action_probs`, for inspection and tests.

Model files are checked before use (:func:`check_model_zip`, then :meth:`GeneralistPolicy.load`);
each refusal is a :class:`ModelFileError` whose one-line message names the file and the problem:
missing, empty or a directory; truncated (a zip start without its end-of-archive record); not a
zip at all; a corrupt member; a zip without the Stable-Baselines3 members; a Stable-Baselines3
model of another algorithm (PPO, DQN, SAC, TD3/DDPG: told apart by the hyperparameters SB3
saves in the ``data`` member, which names no class); a manifest of another format or
observation size; and a model whose observation shape or action count is not the generalist's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rlslm_ros.core.features import INTIMATE_M, LEGACY_SIGMA_ENCODING, GeneralistObservation, SigmaEncoding
from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.scenario import Room

__all__ = [
    "GeneralistPolicy",
    "ModelFileError",
    "ModelZipInfo",
    "check_model_zip",
    "one_line",
    "manifest_path",
    "read_manifest",
    "GENERALIST_FORMAT",
    "GENERALIST_FORMATS",
]

# Written into every generalist model's manifest; a model whose observation layout differs
# is refused at load time rather than fed misaligned inputs. Format 1 encoded sigma as
# sigma / 2 over [0, 2]; format 2 records its sigma encoding in the manifest.
GENERALIST_FORMAT = "rlslm-generalist/2"
LEGACY_GENERALIST_FORMAT = "rlslm-generalist/1"
# Every format GeneralistPolicy.load reads.
GENERALIST_FORMATS = (GENERALIST_FORMAT, LEGACY_GENERALIST_FORMAT)
SB3_ZIP_MEMBERS = ("data", "policy.pth")
# Every zip archive starts with a local file header.
ZIP_MAGIC = b"PK\x03\x04"
# torch.save writes a zip (current format) or, in the legacy format, a pickle (protocol 2+).
TORCH_MAGICS = (ZIP_MAGIC, b"\x80")
# How much of a foreign file's start, and of an exception's text, a message quotes.
QUOTE_BYTES = 16
MAX_REASON_CHARS = 200
# SB3's 'data' member names no algorithm, but each saves its own hyperparameters: the first
# marker found names the algorithm (A2C's keys are a subset of PPO's).
ALGORITHM_MARKERS = (
    ("PPO", "clip_range"),
    ("DQN", "exploration_rate"),
    ("SAC", "target_entropy"),
    ("TD3/DDPG", "policy_delay"),
    ("an off-policy algorithm", "buffer_size"),
)
A2C_KEYS = ("n_steps", "gae_lambda", "vf_coef", "ent_coef")


class ModelFileError(ValueError):
    """A model file cannot be used; the one-line message names the file and the problem."""


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message``; a long line is cut after its first sentence, and
    at :data:`MAX_REASON_CHARS` characters at most."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__
    if len(text) > MAX_REASON_CHARS and ". " in text:
        text = text[: text.index(". ") + 1]
    return text if len(text) <= MAX_REASON_CHARS else text[: MAX_REASON_CHARS - 3] + "..."


@dataclass(frozen=True)
class ModelZipInfo:
    """What the ``data`` member of a Stable-Baselines3 zip says, read without torch.

    :param algorithm: ``"A2C"`` (anything else is refused by :func:`check_model_zip`)
    :param obs_shape: the observation space's shape, or None when it has none (e.g. Dict)
    :param n_actions: the number of discrete actions, or None for another action space
    :param action_space: the action space, e.g. ``"Discrete(20)"`` or ``"Box (2,)"``
    """

    algorithm: str
    obs_shape: tuple[int, ...] | None
    n_actions: int | None
    action_space: str


def manifest_path(model_path: str | Path) -> Path:
    """The manifest JSON that sits next to a model zip (``x.zip`` -> ``x.json``)."""
    return Path(model_path).with_suffix(".json")


def read_manifest(model_path: str | Path) -> dict[str, Any]:
    """The model's manifest, or an empty dict when there is none."""
    path = manifest_path(model_path)
    if not path.is_file():
        return {}
    where = f"model file {str(model_path)!r}: its manifest {str(path)!r}"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{where} is unreadable: {one_line(exc)}") from None
    if not isinstance(manifest, dict):
        raise ModelFileError(f"{where} is not a JSON object")
    return manifest


def _space_field(space: Any, key: str) -> Any:
    """A field of an SB3-serialised gymnasium space (a JSON value, or its text as SB3 stores most)."""
    if not isinstance(space, dict) or key not in space:
        return None
    value = space[key]
    if not isinstance(value, str):
        return value
    try:
        return json.loads(value)
    except ValueError:
        return None


def _zip_info(path: Path, data: dict[str, Any]) -> ModelZipInfo:
    """Algorithm and spaces from an SB3 ``data`` dict; refuses another algorithm."""
    for name, marker in ALGORITHM_MARKERS:
        if marker in data:
            raise ModelFileError(
                f"model file {str(path)!r} is a Stable-Baselines3 {name} model (it saves {marker!r}); "
                "rlslm_ros models are A2C (rlslm-train)"
            )
    missing = [key for key in A2C_KEYS if key not in data]
    if missing:
        raise ModelFileError(
            f"model file {str(path)!r} is not a Stable-Baselines3 A2C model (its settings lack {', '.join(missing)})"
        )
    obs_space, act_space = data.get("observation_space"), data.get("action_space")
    shape = _space_field(obs_space, "_shape")
    n = _space_field(act_space, "n")
    act_shape = _space_field(act_space, "_shape")
    kind = str(act_space.get(":type:", "")) if isinstance(act_space, dict) else ""
    kind = kind.rsplit(".", 1)[-1].strip("'>") or "unknown"
    n_actions = int(n) if kind == "Discrete" and isinstance(n, int) else None
    if n_actions is not None:
        described = f"Discrete({n_actions})"
    elif isinstance(act_shape, list):
        described = f"{kind} {tuple(act_shape)}"
    else:
        described = kind
    return ModelZipInfo(
        algorithm="A2C",
        obs_shape=tuple(int(v) for v in shape) if isinstance(shape, list) else None,
        n_actions=n_actions,
        action_space=described,
    )


def _starts_with(archive: zipfile.ZipFile, member: str, prefixes: tuple[bytes, ...]) -> bool:
    with archive.open(member) as stream:
        return stream.read(max(len(p) for p in prefixes)).startswith(prefixes)


def check_model_zip(path: Path) -> ModelZipInfo:
    """Refuse a missing, truncated or foreign file with a one-line reason; describe a good one.

    Reads only the zip directory and the small ``data`` member (no torch, no unpickling).

    :raises FileNotFoundError: when ``path`` does not exist
    :raises ModelFileError: when it is not a readable Stable-Baselines3 A2C zip
    """
    path = Path(path)
    name = repr(str(path))
    if path.is_dir():
        raise ModelFileError(f"model file {name} is a directory, not a model zip")
    if not path.is_file():
        raise FileNotFoundError(f"model file {name} does not exist")
    try:
        size = path.stat().st_size
        with open(path, "rb") as stream:
            head = stream.read(len(ZIP_MAGIC) + QUOTE_BYTES)
        is_zip = zipfile.is_zipfile(path)
    except OSError as exc:
        raise ModelFileError(f"model file {name} cannot be read: {one_line(exc)}") from None
    if size == 0:
        raise ModelFileError(f"model file {name} is empty (0 bytes)")
    if not is_zip:
        if head.startswith(ZIP_MAGIC):
            raise ModelFileError(
                f"model file {name} is truncated: not a zip archive any more ({size} bytes that start like one "
                "but end before the archive's directory); copy or download it again"
            )
        raise ModelFileError(
            f"model file {name} is not a zip archive (it starts with {head[:QUOTE_BYTES]!r}), "
            "so not a Stable-Baselines3 model"
        )
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            broken = archive.testzip()
            missing = [m for m in SB3_ZIP_MEMBERS if m not in names]
            data_bytes = archive.read("data") if not missing and broken is None else b""
            not_torch = [] if missing or broken is not None else [
                m for m in sorted(names) if m.endswith(".pth") and not _starts_with(archive, m, TORCH_MAGICS)
            ]
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, NotImplementedError) as exc:
        raise ModelFileError(f"model file {name} is corrupt: {one_line(exc)}") from None
    if broken is not None:
        raise ModelFileError(f"model file {name} is corrupt: member {broken!r} fails its CRC check")
    if missing:
        raise ModelFileError(
            f"model file {name} is a zip but not a Stable-Baselines3 model (missing {', '.join(missing)})"
        )
    if not_torch:
        raise ModelFileError(f"model file {name} is corrupt: member {not_torch[0]!r} is not a PyTorch file")
    try:
        data = json.loads(data_bytes)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"model file {name}: its 'data' member is not Stable-Baselines3 JSON ({one_line(exc)})") from None
    if not isinstance(data, dict):
        raise ModelFileError(f"model file {name}: its 'data' member is not a JSON object")
    return _zip_info(path, data)


def _check_spaces(
    source: str, obs_shape: tuple[int, ...], n_actions: int | None, action_space: str, observation: GeneralistObservation
) -> None:
    """Refuse a model whose observation shape or discrete action count is not the generalist's."""
    expected = (observation.size,)
    if tuple(obs_shape) != expected:
        raise ModelFileError(
            f"model file {source!r} expects observations of shape {tuple(obs_shape)}, but the generalist observation "
            f"has shape {expected}; it was trained for another observation mode or version"
        )
    if n_actions != observation.task.n_headings:
        raise ModelFileError(
            f"model file {source!r} has {action_space} actions, expected Discrete({observation.task.n_headings}) headings"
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


class GeneralistPolicy:
    """A trained generalist actor with the intimate-zone shield.

    :param model: a Stable-Baselines3 A2C model whose observation space is the generalist one
    :param observation: the observation builder the model was trained with
    :param shield: whether to mask steps into the intimate zone
    :param room: the room whose walls the policy must respect (for :meth:`next_yaw`)
    :param intimate_m: the shield's radius (m)
    :param sigma_encoding: the sigma encoding the model was trained with. Observations always
        come in ``observation``'s encoding (the current one, as environments build them); for a
        model trained with another, :meth:`act` re-encodes the sigma feature before the actor.
    """

    def __init__(
        self,
        model: Any,
        observation: GeneralistObservation = GeneralistObservation(),
        shield: bool = True,
        room: Room = Room(),
        intimate_m: float = INTIMATE_M,
        source: str = "<model>",
        sigma_encoding: SigmaEncoding | None = None,
    ) -> None:
        _check_spaces(source, tuple(model.observation_space.shape or ()), getattr(model.action_space, "n", None),
                      str(model.action_space), observation)
        self.model = model
        self.observation = observation
        self.shield = shield
        self.room = room
        self.intimate_m = intimate_m
        self.source = source
        self.sigma_encoding = sigma_encoding if sigma_encoding is not None else observation.sigma_encoding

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
            raise ValueError(f"sigma {sigma:g} is above the {self.max_sigma:g} that model {self.source!r} was trained on")

    @classmethod
    def load(cls, path: str | Path, shield: bool = True, room: Room = Room(), device: str = "cpu") -> "GeneralistPolicy":
        """Load a generalist model zip, refusing anything else with a one-line error.

        The file, its manifest (when present) and the zip's saved spaces are checked before
        torch loads anything, so a foreign file is refused quickly.

        :raises FileNotFoundError: when the file does not exist
        :raises ModelFileError: when it is truncated, foreign, or of another observation layout
        """
        path = Path(path)
        observation = GeneralistObservation()
        info = check_model_zip(path)
        manifest = read_manifest(path)
        if manifest and manifest.get("format") not in GENERALIST_FORMATS:
            raise ModelFileError(
                f"model file {str(path)!r}: manifest format {manifest.get('format')!r} is not {GENERALIST_FORMAT!r} "
                f"(nor the older {LEGACY_GENERALIST_FORMAT!r})"
            )
        if manifest and manifest.get("obs_size") != observation.size:
            raise ModelFileError(
                f"model file {str(path)!r}: its manifest says obs_size {manifest.get('obs_size')!r}, but this "
                f"version's generalist observation has {observation.size} values; retrain it with this version"
            )
        if info.obs_shape is not None:
            _check_spaces(str(path), info.obs_shape, info.n_actions, info.action_space, observation)
        sigma_encoding = _manifest_sigma_encoding(path, manifest)
        # An ablation model probes the field of the SLM variant it was trained under.
        variant = (manifest or {}).get("slm_variant", "full")
        try:
            observation = dataclasses.replace(observation, params=SLMParams.variant(variant))
        except (ValueError, TypeError, AttributeError) as exc:
            raise ModelFileError(f"model file {str(path)!r}: its manifest names SLM variant {variant!r}: {exc}") from exc
        from rlslm_ros.core.rollout import load_sb3_model

        return cls(load_sb3_model(path, device), observation, shield=shield, room=room, source=str(path),
                   sigma_encoding=sigma_encoding)

    @property
    def task(self) -> TaskParams:
        """Task constants (step length, headings) of the observation."""
        return self.observation.task

    def action_probs(self, obs: np.ndarray) -> np.ndarray:
        """The actor's probabilities over relative actions, shape (..., n_headings)."""
        import torch

        batch = np.asarray(obs, dtype=np.float32)
        single = batch.ndim == 1
        tensor = torch.as_tensor(batch.reshape(-1, batch.shape[-1]))
        with torch.no_grad():
            probs = self.model.policy.get_distribution(tensor).distribution.probs.cpu().numpy()
        return probs[0] if single else probs

    def act(self, obs: np.ndarray, deterministic: bool = True, rng: np.random.Generator | None = None) -> np.ndarray:
        """Relative action(s) for observation(s), after the shield.

        :param obs: shape (size,) or (batch, size)
        :param deterministic: take the most probable safe action, else sample among safe ones
        :param rng: generator for sampling (default: a fresh one)
        :return: int array of shape () or (batch,)
        """
        obs = np.asarray(obs, dtype=np.float32)
        probs = np.atleast_2d(self.action_probs(self._model_input(obs)))
        if self.shield:
            safe = np.atleast_2d(self.observation.safe_mask(obs, self.intimate_m))
            clearance = np.atleast_2d(np.asarray(obs)[..., self.observation.clearance_slice()])
            none_safe = ~safe.any(axis=1)
            # Where every step enters someone's zone, the step with the most clearance is taken.
            safe[none_safe] = clearance[none_safe] >= clearance[none_safe].max(axis=1, keepdims=True)
            probs = np.where(safe, probs + 1e-12, 0.0)
            probs /= probs.sum(axis=1, keepdims=True)
        if deterministic:
            actions = probs.argmax(axis=1)
        else:
            rng = rng or np.random.default_rng()
            actions = np.array([rng.choice(len(p), p=p) for p in probs])
        return actions[0] if obs.ndim == 1 else actions

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """Stable-Baselines3-style ``predict`` for a generalist-mode environment."""
        return self.act(observation, deterministic), state

    def next_yaw(
        self, robot_xy: np.ndarray, robot_yaw: float, goal_xy: np.ndarray, persons: np.ndarray, sigma: float
    ) -> float:
        """Heading (rad) of the next 0.45 m step: one of the 20 discrete headings.

        :param robot_xy: robot position (m), shape (2,)
        :param robot_yaw: robot yaw (rad); the generalist does not use it
        :param goal_xy: goal position (m), shape (2,)
        :param persons: shape (k, 3): x (m), y (m), yaw (rad)
        :param sigma: weight of social comfort, in [0, :attr:`max_sigma`]
        """
        robot = np.asarray(robot_xy, dtype=np.float64).reshape(2)
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        people = np.asarray(persons, dtype=np.float64).reshape(-1, 3)
        obs = self.observation.build(robot, goal, people, float(sigma), self.room)
        relative = int(self.act(obs, deterministic=True))
        absolute = self.observation.absolute_action(relative, robot, goal)
        yaw = self.task.heading_yaw_rad(absolute)
        return yaw if yaw <= math.pi else yaw - 2 * math.pi
