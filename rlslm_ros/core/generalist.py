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
keeps the ones that come nearest to it. When nobody in view walks (:class:`StandingShield`),
the actor's own choice of a move may pass closer, down to 5 mm between the discs, and the robot
goes to the least visited of the allowed places (a new one first): among standing persons a
stay or a move back would repeat forever. There it also plans the route: of the allowed moves the
actor rates close to its best, it takes the one whose step cost plus the comfort cost-to-go at
its end (:mod:`rlslm_ros.core.cost_to_go`, the least cost of the rest of the way over the whole
scene) is least (:class:`~rlslm_ros.core.cost_to_go.ComfortChoice`).

:class:`GeneralistPolicy` is a :class:`rlslm_ros.core.policy.Policy` for a
``SocialNavEnv(obs_mode="generalist")``; :meth:`GeneralistPolicy.action_probs` is for
inspection and tests. :meth:`GeneralistPolicy.load` checks the model file
(:mod:`rlslm_ros.core.model_files`), its manifest (format, observation size, sigma encoding,
SLM variant) and its saved spaces before torch loads anything.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rlslm_ros.core.cost_to_go import ComfortChoice, ComfortCostToGo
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
from rlslm_ros.core.numpy_actor import NumpyActor
from rlslm_ros.core.params import SLMParams, TaskParams, check_settings
from rlslm_ros.core.policy import Policy
from rlslm_ros.core.slm import discomfort
from rlslm_ros.core.world import GeodesicField, MapError, Obstacle, StaticMap

__all__ = ["GeneralistPolicy", "PolicyLoadError", "StandingDetour", "StandingShield", "WalkerShield", "load_policy"]

# A listed person faster than this (m/s) counts as walking; slower ones as standing.
WALKING_MPS = 0.05
# A detour disc shrunk for a person the robot is close to ends this far (m) short of the robot.
DETOUR_DISC_GAP_M = 0.05
# ComfortChoice's totals (step cost + cost-to-go) this close, relative, are equal.
TIE_TOLERANCE = 1e-9


def _anyone_walks(persons: np.ndarray) -> bool:
    """Whether any of the persons, (k, 5) with velocities (m/s), is faster than ``WALKING_MPS``."""
    return bool(np.any(np.hypot(persons[:, 3], persons[:, 4]) > WALKING_MPS))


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
    """

    margin_s: float = 0.15
    hold_steps: int = 3
    hold_margin_s: float = 0.2
    near_best_m: float = 0.05

    def __post_init__(self) -> None:
        check_settings(self, ("margin_s", "hold_margin_s", "near_best_m"), ("hold_steps",))


@dataclass(frozen=True)
class StandingShield:
    """How the shield keeps the robot going when nobody in view walks.

    A scene of standing persons does not change while the robot waits, and the actor decides the
    same in the same place; so a stay, or a move back to where it has been, would repeat forever.

    :param squeeze_m: the actor's own choice may pass a standing person down to this distance (m,
        centre to centre; the two discs touch at 0.6 m, so 5 mm apart): a standing person is where
        the observation says, so the shield's margin for walkers' guesses is not needed
    :param revisit_m: the safe moves that end within this (m) of the fewest places visited on the
        way to the current goal (here, for the stay, among them) are the ones kept: a new place
        first, then the least visited
    :param memory_steps: how many visited places are kept
    """

    squeeze_m: float = 0.605
    revisit_m: float = 0.05
    memory_steps: int = 1000

    def __post_init__(self) -> None:
        check_settings(self, ("squeeze_m", "revisit_m"), ("memory_steps",))


@dataclass(frozen=True)
class StandingDetour:
    """How the robot leaves a place where standing persons hold it back from the goal.

    Among standing persons the distance to the goal (the map's geodesic D) can lead into a gap
    the shield will not let the robot through: the actor keeps heading for it, and the robot
    searches the place step by step. When D has not reached a new low for ``patience_steps``
    steps and nobody walks, the policy decides on the observation built with another distance
    field to the goal, on the map with every standing person a disc the robot's centre keeps
    ``clearance_m`` from (a navigation function around them), for the rest of the way to the
    goal; its move is then taken in the environment's own frame. Where no way around exists (the
    goal among them), nothing changes.

    :param patience_steps: steps without a new lowest D before the detour
    :param clearance_m: how far (m, centre to centre) the detour field keeps the robot from each
        standing person; shrunk for a person the robot is already closer to
    :param resolution_m: the cell of the field's grid in free space (m); on a map, the map's
    :param margin_m: in free space, how far (m) the grid reaches beyond the robot, the goal and
        the persons
    :param rebuild_m: a person that has moved more than this (m) since the field was made (the
        nodes' tracks) makes it anew
    """

    patience_steps: int = 5
    clearance_m: float = 0.8
    resolution_m: float = 0.1
    margin_m: float = 3.0
    rebuild_m: float = 0.25

    def __post_init__(self) -> None:
        check_settings(self, ("clearance_m", "resolution_m", "margin_m", "rebuild_m"), ("patience_steps",),
                        zero_allowed=False)

    def field(self, world: StaticMap | None, robot_xy: np.ndarray, goal_xy: np.ndarray, persons_xy: np.ndarray,
              robot_radius_m: float) -> GeodesicField | None:
        """The distance field to the goal around the standing persons (m), or None where the goal
        lies among them or no way reaches it from the robot.

        :param world: the map; None: free space, a square grid centred on the robot
        :param robot_xy: the robot (m), shape (2,)
        :param goal_xy: the goal (m), shape (2,)
        :param persons_xy: the standing persons (m), shape (k, 2)
        :param robot_radius_m: the robot's disc (m)
        """
        robot = np.asarray(robot_xy, dtype=np.float64)
        goal = np.asarray(goal_xy, dtype=np.float64)
        persons = np.asarray(persons_xy, dtype=np.float64).reshape(-1, 2)
        # a disc the robot already stands in is shrunk to leave it outside
        near = np.linalg.norm(persons - robot, axis=1) - robot_radius_m - DETOUR_DISC_GAP_M
        radii = np.minimum(self.clearance_m - robot_radius_m, near)
        discs = [Obstacle("circle", center=(float(x), float(y)), radius_m=float(r))
                 for (x, y), r in zip(persons, radii, strict=True) if r > 0]
        if not discs:
            return None
        if world is None:
            reach = np.max(np.abs(np.vstack([goal, persons]) - robot)) + self.margin_m
            cells = 2 * int(math.ceil(reach / self.resolution_m))
            half = 0.5 * cells * self.resolution_m
            try:
                world = StaticMap.from_obstacles(discs, self.resolution_m, bounds=(
                    robot[0] - half, robot[1] - half, robot[0] + half, robot[1] + half), source="standing persons")
            except MapError:
                return None
        else:
            world = StaticMap.from_obstacles(discs, base=world, source="standing persons")
        try:
            around = GeodesicField(world, goal, robot_radius_m)
        except MapError:
            return None
        return around if bool(around.reachable(robot)) else None


@dataclass
class _Progress:
    """The episode's way to the goal, for :class:`StandingDetour`: the lowest D so far, the steps
    since it was reached, and the detour field once one is taken (with the persons it was made
    around, also when none could be made)."""

    best_m: float = math.inf
    since_best: int = 0
    detouring: bool = False
    field: GeodesicField | None = None
    field_persons: np.ndarray | None = None
    # the comfort cost-to-go of ComfortChoice, and the persons, sigma and map it was made for
    cost_to_go: ComfortCostToGo | None = None
    cost_persons: np.ndarray | None = None
    cost_sigma: float = math.nan
    cost_map: Any = None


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
    :param standing: how the shield keeps the robot going when nobody in view walks; None: not at
        all. Its memory of visited places needs positions, so it works only while the policy is
        bound to an environment (:meth:`reset`, :meth:`resume`).
    :param detour: how the robot leaves a place where standing persons hold it back; None: never.
        Bound to an environment only, as ``standing``.
    :param choice: how the deterministic move is taken from the comfort cost-to-go while nobody in
        view walks; None: the actor's most likely allowed move. Bound to an environment only,
        with the shield on. Training drives its episodes without it: the actor learns the
        oracle's moves on its own.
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
        standing: StandingShield | None = StandingShield(),
        detour: StandingDetour | None = StandingDetour(),
        choice: ComfortChoice | None = ComfortChoice(),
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
        self.standing = standing
        self.detour = detour if isinstance(observation, GeneralistObservation) else None
        self.choice = choice if isinstance(observation, GeneralistObservation) else None
        self._env: Any = None
        self._visited: deque[np.ndarray] | None = None
        self._progress = _Progress()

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
             walkers: WalkerShield | None = WalkerShield(),
             standing: StandingShield | None = StandingShield(),
             detour: StandingDetour | None = StandingDetour(),
             choice: ComfortChoice | None = ComfortChoice()) -> GeneralistPolicy:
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
                   sigma_encoding=sigma_encoding, walkers=walkers, standing=standing, detour=detour,
                   choice=choice)

    def reset(self, env: Any) -> None:
        """Bind to ``env`` for a new episode (the memory of visited places starts empty).

        :raises ValueError: for another observation mode, another SLM variant, or a sigma (or
            sigma range) above the model's
        """
        self._bind(env)
        self._visited = deque(maxlen=self.standing.memory_steps if self.standing is not None else 1)
        self._progress = _Progress()

    def resume(self, env: Any) -> None:
        """Bind to ``env``, reset to the next state of the episode under way (the places visited so
        far are kept); without one under way the same as :meth:`reset`.

        :raises ValueError: as :meth:`reset`
        """
        if self._visited is None:
            self.reset(env)
            return
        self._bind(env)

    def _bind(self, env: Any) -> None:
        base = getattr(env, "unwrapped", env)
        if getattr(base, "obs_mode", self.obs_mode) != self.obs_mode:
            raise ValueError(f"generalist model {self.source!r} needs an environment with obs_mode={self.obs_mode!r}, "
                             f"got {base.obs_mode!r}")
        if getattr(base, "slm_params", self.slm_params) != self.slm_params:
            raise ValueError(f"generalist model {self.source!r} was trained under another SLM variant than its "
                             "environment's")
        sigma_range = getattr(base, "sigma_range", None)
        self.require_sigma(sigma_range[1] if sigma_range is not None else getattr(base, "sigma", 0.0))
        self._env = base

    @property
    def task(self) -> TaskParams:
        """Task constants (step length, headings) of the observation."""
        return self.observation.task

    def action_probs(self, obs: np.ndarray) -> np.ndarray:
        """The actor's probabilities over the layout's actions, shape (..., n_actions)."""
        import torch

        batch = np.asarray(obs, dtype=np.float32)
        single = batch.ndim == 1
        flat = batch.reshape(-1, batch.shape[-1])
        actor = self._numpy_actor()
        if actor is not None:
            probs = actor.probs(flat)
        else:
            with torch.no_grad():
                probs = self.model.policy.get_distribution(torch.as_tensor(flat)).distribution.probs.cpu().numpy()
        return probs[0] if single else probs

    def _numpy_actor(self) -> NumpyActor | None:
        """The actor copied into numpy (:mod:`rlslm_ros.core.numpy_actor`), copied again when the
        weights have changed; None when the architecture is not one it knows."""
        policy = self.model.policy
        actor = getattr(self, "_actor_copy", None)
        if actor is False:
            return None
        if actor is None or not actor.is_current(policy):
            actor = NumpyActor.from_policy(policy)
            self._actor_copy = actor if actor is not None else False
        return actor

    def _standing_moves(self, obs: np.ndarray, allowed: np.ndarray, wanted: np.ndarray,
                        rows: np.ndarray, field: GeodesicField | None = None) -> np.ndarray:
        """``allowed`` (batch, n_actions) with :class:`StandingShield`'s rules in ``rows`` (batch,):
        the actor's choice of a move passes a standing person down to ``squeeze_m``, and, for a single
        bound observation, only the allowed moves to the least visited places are kept."""
        st = self.standing
        assert st is not None
        allowed = allowed.copy()
        r = np.flatnonzero(rows)
        squeeze_m = min(st.squeeze_m, self.intimate_m)
        fits = self.observation.map_free(obs) & (self.observation.clearances_m(obs) >= squeeze_m)
        # a move, not the stay: waiting among standing persons changes nothing
        squeezed = fits[r, wanted[r]] & (wanted[r] != self.observation.stay_action)
        allowed[r, wanted[r]] |= squeezed
        if self._env is not None and self._visited is not None and len(obs) == 1 and rows[0] and allowed[0].any():
            visits = self._visits(field)
            allowed[0] &= visits <= visits[allowed[0]].min()
        return allowed

    def _visits(self, field: GeodesicField | None = None) -> np.ndarray:
        """How often (n_actions,) each action's end has been visited (within ``revisit_m``), here
        included; the actions' reference heading set by ``field`` (None: the environment's own)."""
        assert self.standing is not None and self._visited is not None
        env = self._env
        here = np.asarray(env.agent_xy, dtype=np.float64)
        _, k = env.motion_of_action(0, geodesic=field)  # relative heading 0 in the world frame
        yaw = self.task.heading_yaw_rad(k)
        c, s = math.cos(yaw), math.sin(yaw)
        ends = here + self.observation.moves_m() @ np.array([[c, s], [-s, c]])
        places = np.vstack([here[None, :], *self._visited]) if self._visited else here[None, :]
        near = np.linalg.norm(ends[:, None, :] - places[None, :, :], axis=-1) < self.standing.revisit_m
        return np.count_nonzero(near, axis=1)

    def _walker_moves(self, obs: np.ndarray, safe: np.ndarray, gaps: Any) -> np.ndarray:
        """The safe moves the walker lookahead keeps, (batch, n_actions): the first non-empty of
        those that leave the walkers their margins and a way on, those that keep a way on without
        the step margin (the held move keeps its own), and those nearest to keeping one; all
        False where nothing is safe (the fallback decides)."""
        w = self.walkers
        assert w is not None
        o = np.atleast_2d(obs)
        first, ahead = self.observation.walker_slack_m(o, self.intimate_m, w.margin_s, w.hold_steps,
                                                       w.hold_margin_s, gaps=gaps)
        _, plain = self.observation.walker_slack_m(o, self.intimate_m, 0.0, w.hold_steps, w.hold_margin_s,
                                                   gaps=gaps)
        best = np.max(np.where(safe, plain, -np.inf), axis=1, keepdims=True)
        tiers = (safe & (first >= 0) & (ahead >= 0), safe & (plain >= 0), safe & (plain >= best - w.near_best_m))
        allowed = safe
        for tier in reversed(tiers):
            allowed = np.where(tier.any(axis=1, keepdims=True), tier, allowed)
        return allowed

    def act(self, obs: np.ndarray, deterministic: bool = True, rng: np.random.Generator | None = None) -> Any:
        """Relative action(s) for observation(s), after the shield; bound to an environment, on
        :class:`StandingDetour`'s field when the robot takes the detour (the action is then the
        environment's own for the same move).

        :param obs: shape (size,) or (batch, size)
        :param deterministic: take the most probable safe action, else sample among safe ones
        :param rng: generator for sampling (default: a fresh one)
        :return: int array of shape () or (batch,)
        """
        obs = np.asarray(obs, dtype=np.float32)
        bound = obs.ndim == 1 and self._env is not None and self._visited is not None
        field = self._detour_field() if bound and self.shield and self.detour is not None else None
        if field is None:
            actions = self._decide(obs, deterministic, rng, choose=bound and deterministic)
        else:
            env = self._env
            turn = int(self._decide(env.observe(field), deterministic, rng, field)[0])
            length, k = env.motion_of_action(turn, geodesic=field)
            actions = np.array([env.action_of_heading(k, length)])
        if bound:
            self._visited.append(np.array(self._env.agent_xy, dtype=np.float64))
        return actions[0] if obs.ndim == 1 else actions

    def warm_up(self) -> None:
        """Make and query a detour field on a small scene (:meth:`StepPolicy.warm_up`): the first
        one loads the fast marching and compiles its kernels."""
        if self.detour is not None:
            persons = np.array([[1.5, -0.5], [1.5, 0.5]])
            field = self.detour.field(None, np.zeros(2), np.array([3.0, 0.0]), persons, self.task.robot_radius_m)
            if field is not None:
                field.descent_direction(np.zeros(2))

    def _detour_field(self) -> GeodesicField | None:
        """Track the bound episode's progress; the detour field when the robot takes the detour
        (:class:`StandingDetour`), else None."""
        detour, env, progress = self.detour, self._env, self._progress
        assert detour is not None
        here = env.distance_to_goal_m
        if here < progress.best_m - 1e-9:
            progress.best_m, progress.since_best = here, 0
        else:
            progress.since_best += 1
        if not progress.detouring and progress.since_best < detour.patience_steps:
            return None
        persons = env.persons_state  # (k, 5): x, y, yaw, vx, vy
        if _anyone_walks(persons):
            return None  # the walker shield's domain
        progress.detouring = True
        made = progress.field_persons
        xy = persons[:, :2]
        if made is None or made.shape != xy.shape or (len(xy) and float(np.max(np.abs(made - xy))) > detour.rebuild_m):
            progress.field = detour.field(env.scenario.static_map, env.agent_xy, env.goal_xy, xy,
                                          env.task.robot_radius_m)
            progress.field_persons = xy.copy()
        return progress.field

    def _decide(self, obs: np.ndarray, deterministic: bool, rng: np.random.Generator | None,
                field: GeodesicField | None = None, choose: bool = False) -> np.ndarray:
        """The shielded actions (batch,) for observations (size,) or (batch, size) whose reference
        heading ``field`` sets (None: the bound environment's own); with ``choose``, the one
        observation is the bound environment's and :attr:`choice` takes the move."""
        probs = np.atleast_2d(self.action_probs(self._model_input(obs)))
        wanted = probs.argmax(axis=1)
        if self.shield:
            safe = np.atleast_2d(self.observation.safe_mask(obs, self.intimate_m))
            lookahead = getattr(self.observation, "recoverable_mask", None)
            if lookahead is not None:
                # one pass of the geometry serves every lookahead below
                gaps = self.observation.walker_gaps_m(np.atleast_2d(obs), self.walkers.hold_steps
                                                      if self.walkers is not None else 1)
                # prefer moves from which the walking persons still leave a way on
                ahead = safe & lookahead(obs, self.intimate_m, gaps=gaps)
                allowed = np.where(ahead.any(axis=1, keepdims=True), ahead, safe)
                walking = np.any(gaps.present & (gaps.speed > WALKING_MPS), axis=-1)  # (batch,)
                if self.walkers is not None and walking.any():
                    allowed = np.where(walking[:, None], self._walker_moves(obs, safe, gaps), allowed)
                if self.standing is not None and not walking.all():
                    allowed = self._standing_moves(np.atleast_2d(obs), allowed, wanted, ~walking, field)
                safe = allowed
            none_safe = ~safe.any(axis=1)
            if none_safe.any():
                # Where every move is unsafe, the one with the most person clearance off the map is taken.
                score = np.atleast_2d(self.observation.fallback_scores(obs))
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
            if choose and self.shield and self.choice is not None:
                actions[0] = self._comfort_move(safe[0], masked[0], int(actions[0]))
        else:
            rng = rng or np.random.default_rng()
            actions = np.array([rng.choice(len(p), p=p) for p in masked])
        return actions

    def _comfort_move(self, allowed: np.ndarray, probs: np.ndarray, chosen: int) -> int:
        """The bound environment's move by :attr:`choice` among the ``allowed`` actions (their
        shielded probabilities ``probs``); ``chosen`` where it does not apply (someone walks, no
        way reaches the goal)."""
        env, choice = self._env, self.choice
        assert choice is not None
        persons = env.persons_state
        # persons whom the scene's crowd moves may walk off at any step (a CrowdNav crossing starts
        # at rest, and a jam halts it): the cost-to-go is for persons who stand
        if env.scenario.crowd.model != "static" or _anyone_walks(persons):
            return chosen
        candidates = np.flatnonzero(allowed & (probs >= choice.share_of_best * probs[allowed].max()))
        if len(candidates) < 2:
            return chosen
        togo = self._cost_to_go()
        task = self.task
        agent = np.asarray(env.agent_xy, dtype=np.float64)
        moves, yaws = self.observation.action_moves(agent, env.goal_xy, env.geodesic)
        ends = agent + moves[candidates]
        yaw = np.where(np.isnan(yaws[candidates]), env.agent_yaw, yaws[candidates])
        social = discomfort(ends, yaw, env.persons_array, self.slm_params)
        reached = np.hypot(*(ends - env.goal_xy).T) < task.step_length_m
        total = np.where(reached, 0.0, task.alpha + env.sigma * social + togo.cost(ends))
        if not np.isfinite(total).any():
            return chosen
        # the least total; among the totals within rounding of it (mirror moves in free space
        # tie exactly, and a scene moved far off or turned must tie them the same way), the move
        # the actor rates higher
        least = total.min()
        tied = np.flatnonzero(total <= least + TIE_TOLERANCE * max(1.0, abs(least)))
        return int(candidates[tied[np.argmax(probs[candidates[tied]])]])

    def _cost_to_go(self) -> ComfortCostToGo:
        """The bound episode's comfort cost-to-go, made anew when a standing person has moved (or
        turned) since, sigma or the map changed, or the robot left its grid."""
        env, choice, progress = self._env, self.choice, self._progress
        assert choice is not None
        persons = np.asarray(env.persons_array, dtype=np.float64)
        made = progress.cost_persons
        togo = progress.cost_to_go
        stale = (togo is None or made is None or made.shape != persons.shape or progress.cost_sigma != env.sigma
                 or progress.cost_map is not env.scenario.static_map or not bool(togo.covers(env.agent_xy)))
        if not stale and len(persons):
            turned = np.abs((persons[:, 2] - made[:, 2] + math.pi) % (2 * math.pi) - math.pi)
            stale = bool(np.max(np.hypot(*(persons[:, :2] - made[:, :2]).T)) > choice.rebuild_m
                         or np.max(turned) > choice.rebuild_rad)
        if stale:
            togo = choice.cost_to_go(env.scenario.static_map, env.agent_xy, env.goal_xy, persons, env.sigma,
                                     self.task, self.slm_params)
            progress.cost_to_go, progress.cost_persons = togo, persons.copy()
            progress.cost_sigma, progress.cost_map = float(env.sigma), env.scenario.static_map
        assert togo is not None
        return togo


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
