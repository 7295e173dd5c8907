"""The generalist observation: goal-aligned SLM features that work for any layout and person count.

The paper's observation (agent position plus each person's relative pose) ties a policy to one
scene with a fixed number of persons. This one describes what each possible step would cost:

- Headings are counted from the lattice heading nearest the goal direction: relative heading j
  is absolute heading ``(g + j) mod n`` where ``g = round(goal_bearing / (2 pi / n))``. The
  generalist's action j means that heading, so the policy is the same wherever the scene sits
  and however it is rotated (up to the lattice's 18 degrees).
- For every relative heading j:
  - the progress one step along it would earn, ``(D - D') / l`` in [-1, 1];
  - the SLM discomfort R_s, with the agent facing along j, at ``PROBE_DISTANCES_M`` ahead
    (one, two, four and eight steps), compressed as ``sqrt(min(R_s, DISCOMFORT_CAP))``;
  - whether each of those probe points is inside the room (the walls end an episode);
  - the clearance of the step itself: the smallest distance from any person to the 0.45 m
    segment the step would walk, over ``CLEARANCE_SCALE_M`` and clipped to 1. It makes the
    intimate zone (0.45 m) directly visible, and :meth:`GeneralistObservation.safe_mask`
    uses the same number to shield the policy from steps into it.
- Three scalars: the goal distance over the room diagonal (clipped to 1), sigma as
  :class:`SigmaEncoding` maps it to [0, 1], and the residual angle between the goal bearing and
  relative heading 0, in units of half a lattice step ([-1, 1]).

Sigma is encoded as ``log1p(sigma) / log1p(SIGMA_MAX)``: the generalist covers sigma from 0 (the
shortest path) to 24 (paths about 15% longer than the straight line on the generated suites),
and the log keeps the paper's range [0, 2] a third of the feature instead of a twelfth. Models
of the first
format (``rlslm-generalist/1``) were trained on ``sigma / 2`` over [0, 2]:
:data:`LEGACY_SIGMA_ENCODING`.

The discomfort probes sum over all persons, so any count works, 0 and 10,000 included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces
from numba import njit

from rlslm_ros.core.params import SLMParams, TaskParams
from rlslm_ros.core.slm import pair_influence
from rlslm_ros.core.world import StaticMap

__all__ = ["GeneralistObservation", "StaticGeneralistObservation", "PROBE_DISTANCES_M", "SIGMA_MAX",
           "DISCOMFORT_CAP", "SigmaEncoding", "LEGACY_SIGMA_ENCODING", "SigmaDistribution", "segment_clearances_m",
           "moving_clearances_m", "SHIELD_M"]

PROBE_DISTANCES_M = (0.45, 0.9, 1.8, 3.6)
# The sigma range the generalist is trained over is [0, SIGMA_MAX]. At 24 the SLM-optimal path
# is about 15% longer than the straight line on the generated suites (the Pareto sweep of rlslm-bench).
SIGMA_MAX = 24.0
# The paper's sensitivity range, where most training scenes fall (SigmaDistribution).
PAPER_SIGMA_MAX = 2.0
DISCOMFORT_CAP = 4.0  # summed F' above this reads as "very crowded" (the feature saturates)
CLEARANCE_SCALE_M = 1.5  # step clearances beyond this read as "free"
INTIMATE_M = 0.45  # the intimate zone (docs/design.md section 6); the first layouts' shield keeps steps outside it
# The first layouts' goal-distance scale: the paper room's diagonal (m).
PAPER_ROOM_DIAGONAL_M = math.hypot(15.0, 15.0)
# The current layout: the map scan's range (m), the distance scale (m), the persons it lists
# and how far away (m), and the person speed at which the velocity features saturate (m/s).
RAY_MAX_M = 3.6
DISTANCE_SCALE_M = 20.0
NEAREST_PERSONS = 6
PERSON_RANGE_M = 6.0
PERSON_SPEED_SCALE_MPS = 2.0
# The shield's fallback ranks moves by clearance, then (with this small weight, far below a
# clearance step of a centimetre per metre) by how far from the nearest person they end.
FALLBACK_END_WEIGHT = 1e-3
FALLBACK_PROGRESS_WEIGHT = 1e-6
# The current layout's shield: the robot and a person (0.3 m each) may not touch, with a margin (m).
SHIELD_M = 0.65


def _as_map(world: Any) -> StaticMap | None:
    """``world`` as a map: a :class:`StaticMap`, None (free space), or anything with ``to_map()``
    (a :class:`rlslm_ros.core.scenario.Room`)."""
    if world is None or isinstance(world, StaticMap):
        return world
    to_map = getattr(world, "to_map", None)
    if to_map is None:
        raise TypeError(f"world must be a StaticMap, None (free space) or a Room, got {type(world).__name__}")
    return to_map()


class WalkerGaps(NamedTuple):
    """Closest approaches (m) to the listed persons of observations (...), as
    :meth:`GeneralistObservation.walker_gaps_m` computes them (A actions, B next moves, k slots).

    :param present: whether each slot holds a person, (..., k)
    :param speed: their speed (m/s), (..., k)
    :param first: during each action, (..., A, k)
    :param once: during each next move after each action, (..., A, B, k)
    :param held: during each next move held for the hold steps, (..., A, B, k)
    """

    present: np.ndarray
    speed: np.ndarray
    first: np.ndarray
    once: np.ndarray
    held: np.ndarray


@dataclass(frozen=True)
class SigmaEncoding:
    """How sigma enters the observation: clipped to [0, ``max_sigma``], then mapped to [0, 1].

    :param kind: ``"log1p"`` (``log1p(s) / log1p(max_sigma)``) or ``"linear"`` (``s / max_sigma``)
    :param max_sigma: the largest sigma the model was trained on
    """

    kind: str = "log1p"
    max_sigma: float = SIGMA_MAX

    def __post_init__(self) -> None:
        if self.kind not in ("log1p", "linear"):
            raise ValueError(f"sigma encoding kind must be 'log1p' or 'linear', got {self.kind!r}")
        if not (math.isfinite(self.max_sigma) and self.max_sigma > 0):
            raise ValueError(f"sigma encoding max_sigma must be a finite number > 0, got {self.max_sigma!r}")

    def encode(self, sigma: float | np.ndarray) -> float | np.ndarray:
        """The feature in [0, 1] of ``sigma`` (clipped to the trained range first; scalar or array)."""
        s = np.clip(np.asarray(sigma, dtype=np.float64), 0.0, self.max_sigma)
        f = np.log1p(s) / math.log1p(self.max_sigma) if self.kind == "log1p" else s / self.max_sigma
        return float(f) if f.ndim == 0 else f

    def decode(self, feature: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`encode` on [0, 1] (array in, array out)."""
        f = np.clip(np.asarray(feature, dtype=np.float64), 0.0, 1.0)
        if self.kind == "log1p":
            return np.expm1(f * math.log1p(self.max_sigma))
        return f * self.max_sigma

    def to_dict(self) -> dict[str, float | str]:
        """For a model manifest."""
        return {"kind": self.kind, "max_sigma": self.max_sigma}


# The first generalist format: sigma / 2 over the paper's range.
LEGACY_SIGMA_ENCODING = SigmaEncoding("linear", PAPER_SIGMA_MAX)


@dataclass(frozen=True)
class SigmaDistribution:
    """The training distribution of sigma: a share uniform on the paper's range, the rest
    log-uniform above it, so that the paper's range keeps most of the data while the policy
    still learns the long, comfortable paths of large sigma.

    :param low: smallest sigma
    :param high: largest sigma
    :param dense_high: upper end of the uniform part (the paper's range by default)
    :param dense_share: probability of the uniform part
    """

    low: float = 0.0
    high: float = SIGMA_MAX
    dense_high: float = PAPER_SIGMA_MAX
    dense_share: float = 0.6

    def __post_init__(self) -> None:
        values = (self.low, self.high, self.dense_high, self.dense_share)
        if not all(math.isfinite(v) for v in values) or not 0 <= self.low <= self.high:
            raise ValueError(f"sigma distribution needs finite 0 <= low <= high, "
                             f"got low={self.low!r}, high={self.high!r}")
        if not 0.0 <= self.dense_share <= 1.0 or self.dense_high < 0:
            raise ValueError(f"sigma distribution needs dense_share in [0, 1] and dense_high >= 0, got "
                             f"{self.dense_share!r}, {self.dense_high!r}")

    @classmethod
    def uniform(cls, low: float, high: float) -> SigmaDistribution:
        """Plain uniform on [low, high]."""
        return cls(low, high, dense_high=high, dense_share=1.0)

    def sample(self, rng: np.random.Generator) -> float:
        """One sigma: one draw when plain uniform (as ``rng.uniform``), else two (part, value)."""
        if self.high <= self.dense_high:
            return float(rng.uniform(self.low, self.high))
        part, u = rng.random(), rng.random()
        if self.low < self.dense_high and part < self.dense_share:
            return float(self.low + u * (self.dense_high - self.low))
        lo = max(self.low, self.dense_high)
        return float(lo * (self.high / lo) ** u) if lo > 0 else float(u * self.high)


@dataclass(frozen=True)
class StaticGeneralistObservation:
    """The first generalists' observation (model formats 1 and 2): static persons, no map but the
    room's walls, 20 actions. Kept so that those models still run (the ablation generalists, and
    the previous bundled model for comparisons).

    Its "inside" flags say whether a probe point is free of the map (inside the room, for the
    room's map); its goal distance is over the paper room's diagonal.

    :param task: step length and number of headings
    :param params: SLM constants used for the discomfort probes
    :param probe_distances_m: distances ahead (m) at which each heading is probed
    :param sigma_encoding: how sigma becomes its feature
    """

    task: TaskParams = TaskParams()
    params: SLMParams = SLMParams()
    probe_distances_m: tuple[float, ...] = PROBE_DISTANCES_M
    sigma_encoding: SigmaEncoding = SigmaEncoding()

    @property
    def sigma_index(self) -> int:
        """Where the sigma feature sits in the observation vector."""
        return self.size - 2

    @property
    def n_probes(self) -> int:
        """Probe points per heading."""
        return len(self.probe_distances_m)

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return self.task.n_headings * (2 + 2 * self.n_probes) + 3

    def space(self) -> spaces.Box:
        """The observation space: every component is bounded as documented above."""
        n, k = self.task.n_headings, self.n_probes
        low = np.concatenate([-np.ones(n), np.zeros(n * k), np.zeros(n * k), np.zeros(n), [0.0, 0.0, -1.0]])
        high = np.concatenate(
            [np.ones(n), np.full(n * k, math.sqrt(DISCOMFORT_CAP)), np.ones(n * k), np.ones(n), [1.0, 1.0, 1.0]]
        )
        return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    obs_mode = "generalist-v2"

    @property
    def n_actions(self) -> int:
        """Discrete actions: the 20 headings."""
        return self.task.n_headings

    def goal_index(self, agent_xy: np.ndarray, goal_xy: np.ndarray) -> tuple[int, float]:
        """Lattice heading index nearest the goal bearing, and the residual angle (rad)."""
        step_rad = 2 * math.pi / self.task.n_headings
        bearing = math.atan2(goal_xy[1] - agent_xy[1], goal_xy[0] - agent_xy[0])
        g = int(round(bearing / step_rad))
        residual = (bearing - g * step_rad + math.pi) % (2 * math.pi) - math.pi
        return g % self.task.n_headings, residual

    def absolute_action(self, action: int, agent_xy: np.ndarray, goal_xy: np.ndarray) -> int:
        """The absolute heading index (docs/design.md section 1) of relative action ``action``."""
        g, _ = self.goal_index(agent_xy, goal_xy)
        return (g + int(action)) % self.task.n_headings

    def relative_action(self, absolute: int, agent_xy: np.ndarray, goal_xy: np.ndarray) -> int:
        """Inverse of :meth:`absolute_action`: the relative index of an absolute heading."""
        g, _ = self.goal_index(agent_xy, goal_xy)
        return (int(absolute) - g) % self.task.n_headings

    def motion(self, action: int, agent_xy: np.ndarray, goal_xy: np.ndarray, geodesic: Any = None) -> tuple[float, int]:
        """(step length (m), absolute heading index) of ``action``: always a full step."""
        return self.task.step_length_m, self.absolute_action(action, agent_xy, goal_xy)

    def action_of(self, length_m: float, heading: int, agent_xy: np.ndarray, goal_xy: np.ndarray,
                  geodesic: Any = None) -> int:
        """The action of a full step along absolute heading ``heading``."""
        return self.relative_action(heading, agent_xy, goal_xy)

    def build(self, agent_xy: np.ndarray, goal_xy: np.ndarray, persons: np.ndarray, sigma: float,
              world: StaticMap | None = None, geodesic: Any = None, step_time_s: float = 0.45) -> np.ndarray:
        """The observation (float32, shape (size,)) at ``agent_xy`` (m).

        :param agent_xy: agent position (m)
        :param goal_xy: goal position (m)
        :param persons: (k, 3) x (m), y (m), yaw (rad), or (k, 5) with velocities (ignored here)
        :param sigma: weight of social comfort, clipped to the encoding's range in the feature
        :param world: the map (a probe point is "inside" where it is free of it); None: free space
        :param geodesic: unused (this layout measures the straight line)
        :param step_time_s: unused (persons are static in this layout)
        """
        n, task = self.task.n_headings, self.task
        world = _as_map(world)
        agent = np.asarray(agent_xy, dtype=np.float64)
        goal = np.asarray(goal_xy, dtype=np.float64)
        people = np.asarray(persons, dtype=np.float64).reshape(-1, np.asarray(persons).shape[-1] if len(persons) else 3)
        people = people[:, :3]
        g, residual = self.goal_index(agent, goal)
        yaws = 2 * math.pi * (g + np.arange(n)) / n
        unit = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)  # (n, 2)
        dist = float(np.linalg.norm(goal - agent))
        after = agent + task.step_length_m * unit
        progress = (dist - np.linalg.norm(goal - after, axis=1)) / task.step_length_m
        radii = np.asarray(self.probe_distances_m)
        probes = agent + radii[None, :, None] * unit[:, None, :]  # (n, k, 2)
        if len(people):
            per = pair_influence(probes[:, :, None, :], yaws[:, None, None], people[None, None, :, :2],
                                 people[None, None, :, 2], self.params)
            disc = np.sqrt(np.minimum(per.sum(axis=-1), DISCOMFORT_CAP))
        else:
            disc = np.zeros((n, len(radii)))
        if world is None:
            inside = np.ones((n, len(radii)))
        else:
            inside = (world.clearance_m(probes) >= 0.0).astype(np.float64)
        scalars = [min(dist / PAPER_ROOM_DIAGONAL_M, 1.0), self.sigma_encoding.encode(sigma),
                   residual / (math.pi / n)]
        clearance = np.minimum(self.step_clearances_m(agent, unit, people) / CLEARANCE_SCALE_M, 1.0)
        obs = np.concatenate([np.clip(progress, -1.0, 1.0), disc.ravel(), inside.ravel(), clearance, scalars])
        return obs.astype(np.float32)

    def step_clearances_m(self, agent_xy: np.ndarray, unit: np.ndarray, persons: np.ndarray) -> np.ndarray:
        """Smallest person distance (m) to each step segment ``agent -> agent + l * unit[j]``.

        :param agent_xy: agent position (m), shape (2,)
        :param unit: heading unit vectors, shape (n, 2)
        :param persons: (k, 3); with k = 0 every clearance is infinite
        :return: shape (n,)
        """
        return segment_clearances_m(agent_xy, self.task.step_length_m * np.asarray(unit), persons)

    def clearance_slice(self) -> slice:
        """Where the step clearances sit in the observation vector."""
        n, k = self.task.n_headings, self.n_probes
        start = n + 2 * n * k
        return slice(start, start + n)

    def safe_mask(self, obs: np.ndarray, intimate_m: float = INTIMATE_M) -> np.ndarray:
        """Relative actions whose step keeps out of everyone's intimate zone (bool, shape (n,)).

        :param obs: observations from :meth:`build`, shape (size,) or (batch, size)
        :param intimate_m: the zone's radius (m)
        """
        clearance = np.asarray(obs)[..., self.clearance_slice()] * CLEARANCE_SCALE_M
        return clearance >= intimate_m

    def fallback_scores(self, obs: np.ndarray) -> np.ndarray:
        """Where no action is safe, the shield takes the highest of these: the step clearance."""
        return np.asarray(obs)[..., self.clearance_slice()]


def segment_clearances_m(agent_xy: np.ndarray, moves: np.ndarray, persons: np.ndarray) -> np.ndarray:
    """Smallest distance (m) from any (static) person to each segment ``agent -> agent + moves[j]``.

    :param agent_xy: agent position (m), shape (2,)
    :param moves: displacement of each segment (m), shape (n, 2)
    :param persons: (k, >= 2); with k = 0 every clearance is infinite
    :return: shape (n,)
    """
    if not len(persons):
        return np.full(len(moves), np.inf)
    rel = np.asarray(persons, dtype=np.float64)[None, :, :2] - agent_xy  # (1, k, 2)
    lengths = np.linalg.norm(moves, axis=1)
    unit = np.divide(moves, lengths[:, None], out=np.zeros_like(moves), where=lengths[:, None] > 0)
    along = np.clip(np.einsum("nd,nkd->nk", unit, np.broadcast_to(rel, (len(unit),) + rel.shape[1:])),
                    0.0, lengths[:, None])
    nearest = along[..., None] * unit[:, None, :]  # closest point of each segment, (n, k, 2)
    return np.linalg.norm(rel - nearest, axis=-1).min(axis=1)


def moving_clearances_m(agent_xy: np.ndarray, moves: np.ndarray, persons: np.ndarray, duration_s: float) -> np.ndarray:
    """Smallest distance (m) between the agent moving by ``moves[j]`` at constant speed over
    ``duration_s`` and each person walking at its constant velocity over the same time.

    :param agent_xy: agent position (m), shape (2,)
    :param moves: the agent's displacement of each candidate (m), shape (n, 2)
    :param persons: (k, 5): x, y, yaw, vx, vy; k = 0 gives infinity
    :param duration_s: the move's duration (s)
    :return: shape (n,)
    """
    people = np.asarray(persons, dtype=np.float64)
    if not len(people):
        return np.full(len(moves), np.inf)
    agent = np.asarray(agent_xy, dtype=np.float64).reshape(2)
    out = np.empty(len(moves))
    _moving_clearances(float(agent[0]), float(agent[1]), np.ascontiguousarray(people[:, :2]),
                       np.ascontiguousarray(people[:, 3:5]), float(duration_s),
                       np.ascontiguousarray(moves, dtype=np.float64), out)
    return out


@njit(cache=True)
def _moving_clearances(ax: float, ay: float, pos: np.ndarray, vel: np.ndarray, duration_s: float,
                       moves: np.ndarray, out: np.ndarray) -> None:
    """:func:`moving_clearances_m`: per move j, the smallest :func:`_segment_gap_m` over the persons
    of the start offset ``pos - agent`` changing by ``vel duration - move_j`` (the person's
    displacement as seen from the agent)."""
    for j in range(moves.shape[0]):
        best = np.inf
        for i in range(pos.shape[0]):
            gap = _segment_gap_m(pos[i, 0] - ax, pos[i, 1] - ay, vel[i, 0] * duration_s - moves[j, 0],
                                 vel[i, 1] * duration_s - moves[j, 1])
            best = min(best, gap)
        out[j] = best


@dataclass(frozen=True)
class GeneralistObservation:
    """The generalist's observation (model format 3): maps, walking people, and 41 actions.

    The reference heading is the lattice heading nearest the direction in which the geodesic
    distance D to the goal falls fastest (the goal's bearing wherever the goal is in line of
    sight, so in free space this frame is the first layout's). Relative action j < n is a full
    step along the j-th heading from the reference, n + j a half step along it, 2n the stay
    (hold for one step duration). For each relative heading j it holds:

    - the progress of a full step, ``(D - D') / l`` in [-1, 1], with the geodesic D;
    - the SLM discomfort R_s, facing along j, at ``probe_distances_m`` ahead, against the persons
      predicted at their constant velocity to the time the robot would reach the probe, as
      ``sqrt(min(R_s, DISCOMFORT_CAP))``;
    - the free distance of the robot's disc along j against the map (a coarse laser scan),
      capped at ``ray_max_m`` and divided by it;
    - the smallest distance to any person during a full step and during a half step (the persons
      walking at their velocity), over ``CLEARANCE_SCALE_M`` and clipped to 1.

    Then the stay's clearance, four scalars (D over ``distance_scale_m`` clipped to 1; sigma as
    :class:`SigmaEncoding` maps it; the residual angle between the descent direction and heading
    0 in units of half a lattice step; the angle from the descent direction to the goal's bearing
    over pi), and the ``nearest_persons`` persons nearest the robot within ``person_range_m``:
    their position relative to the robot and their velocity, both in the reference frame, over
    ``person_range_m`` and ``PERSON_SPEED_SCALE_MPS``, and a presence flag (zeros when absent).

    :param task: step length, headings, step duration and radii
    :param params: SLM constants used for the discomfort probes
    :param probe_distances_m: distances ahead (m) at which each heading is probed
    :param sigma_encoding: how sigma becomes its feature
    :param ray_max_m: range of the map scan (m)
    :param distance_scale_m: D at which its feature saturates (m)
    :param nearest_persons: how many persons the observation lists
    :param person_range_m: persons farther than this are not listed (m)
    """

    task: TaskParams = TaskParams()
    params: SLMParams = SLMParams()
    probe_distances_m: tuple[float, ...] = PROBE_DISTANCES_M
    sigma_encoding: SigmaEncoding = SigmaEncoding()
    ray_max_m: float = RAY_MAX_M
    distance_scale_m: float = DISTANCE_SCALE_M
    nearest_persons: int = NEAREST_PERSONS
    person_range_m: float = PERSON_RANGE_M

    obs_mode = "generalist"
    PERSON_FEATURES = 5

    @property
    def n_actions(self) -> int:
        """Discrete actions: full steps and half steps along each heading, and the stay."""
        return 2 * self.task.n_headings + 1

    @property
    def stay_action(self) -> int:
        """The index of the stay."""
        return 2 * self.task.n_headings

    @property
    def n_probes(self) -> int:
        """Probe points per heading."""
        return len(self.probe_distances_m)

    def _offsets(self) -> dict[str, slice]:
        return self._offset_table

    @cached_property
    def _offset_table(self) -> dict[str, slice]:
        n, k = self.task.n_headings, self.n_probes
        sizes = [("progress", n), ("discomfort", n * k), ("ray", n), ("full_clearance", n), ("half_clearance", n),
                 ("stay_clearance", 1), ("scalars", 4), ("persons", self.nearest_persons * self.PERSON_FEATURES)]
        out, start = {}, 0
        for name, size in sizes:
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return self._offsets()["persons"].stop

    @property
    def sigma_index(self) -> int:
        """Where the sigma feature sits in the observation vector."""
        return self._offsets()["scalars"].start + 1

    def space(self) -> spaces.Box:
        """The observation space: every component is bounded as documented above."""
        off = self._offsets()
        low, high = np.zeros(self.size), np.ones(self.size)
        low[off["progress"]] = -1.0
        high[off["discomfort"]] = math.sqrt(DISCOMFORT_CAP)
        scalars = off["scalars"]
        low[scalars.start + 2:scalars.stop] = -1.0
        low[off["persons"]] = -1.0
        return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    def reference(self, agent_xy: np.ndarray, goal_xy: np.ndarray, geodesic: Any = None) -> tuple[int, float, float]:
        """(reference heading index g, residual angle (rad), goal bearing minus descent direction (rad))."""
        agent = np.asarray(agent_xy, dtype=np.float64)
        goal = np.asarray(goal_xy, dtype=np.float64)
        bearing = math.atan2(goal[1] - agent[1], goal[0] - agent[0])
        if geodesic is None:
            descent = bearing
        else:
            d = geodesic.descent_direction(agent)
            descent = math.atan2(d[1], d[0]) if np.any(d) else bearing
        step_rad = 2 * math.pi / self.task.n_headings
        g = int(round(descent / step_rad))
        residual = (descent - g * step_rad + math.pi) % (2 * math.pi) - math.pi
        offset = (bearing - descent + math.pi) % (2 * math.pi) - math.pi
        return g % self.task.n_headings, residual, offset

    def motion(self, action: int, agent_xy: np.ndarray, goal_xy: np.ndarray,
               geodesic: Any = None) -> tuple[float, int | None]:
        """(step length (m), absolute heading index) of ``action``; (0, None) for the stay."""
        n = self.task.n_headings
        a = int(action)
        if a == self.stay_action:
            return 0.0, None
        g, _, _ = self.reference(agent_xy, goal_xy, geodesic)
        length = self.task.step_length_m if a < n else 0.5 * self.task.step_length_m
        return length, (g + a % n) % n

    def action_moves(self, agent_xy: np.ndarray, goal_xy: np.ndarray,
                     geodesic: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Every action's displacement (m) in the world frame, (n_actions, 2), and the yaw (rad)
        it leaves the robot facing, (n_actions,): NaN for the stay, which keeps the robot's."""
        g, _, _ = self.reference(agent_xy, goal_xy, geodesic)
        yaws, _, moves = self._headings(g)
        return moves, np.concatenate([yaws, yaws, [math.nan]])

    def action_of(self, length_m: float, heading: int | None, agent_xy: np.ndarray, goal_xy: np.ndarray,
                  geodesic: Any = None) -> int:
        """The action of a move of ``length_m`` (full, half, or 0 for the stay) along ``heading``."""
        if heading is None or length_m <= 0:
            return self.stay_action
        g, _, _ = self.reference(agent_xy, goal_xy, geodesic)
        j = (int(heading) - g) % self.task.n_headings
        return j if length_m > 0.75 * self.task.step_length_m else self.task.n_headings + j

    def build(self, agent_xy: np.ndarray, goal_xy: np.ndarray, persons: np.ndarray, sigma: float,
              world: StaticMap | None = None, geodesic: Any = None, step_time_s: float = 0.45) -> np.ndarray:
        """The observation (float32, shape (size,)) at ``agent_xy`` (m).

        :param agent_xy: agent position (m)
        :param goal_xy: goal position (m)
        :param persons: (k, 5): x (m), y (m), yaw (rad), vx, vy (m/s); (k, 3) means standing still
        :param sigma: weight of social comfort, clipped to the encoding's range in the feature
        :param world: the map; None: free space
        :param geodesic: the distance field to the goal (:class:`rlslm_ros.core.world.GeodesicField`);
            None: the straight line
        :param step_time_s: how long one step takes (s), which sets the persons' predicted motion
        """
        n, task = self.task.n_headings, self.task
        world = _as_map(world)
        agent = np.asarray(agent_xy, dtype=np.float64)
        goal = np.asarray(goal_xy, dtype=np.float64)
        people = _as_moving(persons)
        g, residual, offset = self.reference(agent, goal, geodesic)
        yaws, unit, moves = self._headings(g)
        l_m = task.step_length_m
        ends = np.vstack([agent, agent + l_m * unit])
        if geodesic is None:
            dists = np.linalg.norm(goal - ends, axis=1)
        else:
            dists = geodesic.distance_m(ends)
        with np.errstate(invalid="ignore"):
            progress = np.where(np.isfinite(dists[1:]) & np.isfinite(dists[0]), (dists[0] - dists[1:]) / l_m, -1.0)
        radii = np.asarray(self.probe_distances_m)
        probes = agent + radii[None, :, None] * unit[:, None, :]  # (n, k, 2)
        if len(people):
            speed = l_m / step_time_s
            at = people[None, :, :2] + (radii / speed)[:, None, None] * people[None, :, 3:5]  # (k_probe, m, 2)
            per = pair_influence(probes[:, :, None, :], yaws[:, None, None], at[None, :, :, :],
                                 people[None, None, :, 2], self.params)
            disc = np.sqrt(np.minimum(per.sum(axis=-1), DISCOMFORT_CAP))
        else:
            disc = np.zeros((n, len(radii)))
        if world is None:
            ray = np.ones(n)
        else:
            ray = world.ray_free_m(agent, yaws, task.robot_radius_m, self.ray_max_m) / self.ray_max_m
        clear = np.minimum(moving_clearances_m(agent, moves, people, step_time_s) / CLEARANCE_SCALE_M, 1.0)
        d0 = float(dists[0])
        scalars = [min(d0 / self.distance_scale_m, 1.0) if math.isfinite(d0) else 1.0,
                   self.sigma_encoding.encode(sigma), residual / (math.pi / n), offset / math.pi]
        listed = np.zeros((self.nearest_persons, self.PERSON_FEATURES))
        if len(people):
            rel = people[:, :2] - agent
            gap = np.linalg.norm(rel, axis=1)
            order = [i for i in np.argsort(gap, kind="stable") if gap[i] <= self.person_range_m][: self.nearest_persons]
            if order:
                c, s = math.cos(yaws[0]), math.sin(yaws[0])
                rot = np.array([[c, s], [-s, c]])  # world -> reference frame
                listed[: len(order), 0:2] = (rel[order] @ rot.T) / self.person_range_m
                listed[: len(order), 2:4] = np.clip((people[order, 3:5] @ rot.T) / PERSON_SPEED_SCALE_MPS, -1.0, 1.0)
                listed[: len(order), 4] = 1.0
        obs = np.concatenate([np.clip(progress, -1.0, 1.0), disc.ravel(), ray, clear, scalars, listed.ravel()])
        return obs.astype(np.float32)

    def _headings(self, g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For reference heading g: the yaws (rad) of the relative headings (n,), their unit vectors
        (n, 2) and the actions' displacements (m) in the world frame (2n + 1, 2); read-only, made
        once per g."""
        table = self._heading_table
        if g not in table:
            n, l_m = self.task.n_headings, self.task.step_length_m
            yaws = 2 * math.pi * (g + np.arange(n)) / n
            unit = np.stack([np.cos(yaws), np.sin(yaws)], axis=1)
            moves = np.vstack([l_m * unit, 0.5 * l_m * unit, np.zeros((1, 2))])
            for arr in (yaws, unit, moves):
                arr.setflags(write=False)
            table[g] = (yaws, unit, moves)
        return table[g]

    @cached_property
    def _heading_table(self) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return {}

    def clearances_m(self, obs: np.ndarray) -> np.ndarray:
        """Each action's person clearance (m) as the observation holds it (capped at the scale), (..., 2n + 1)."""
        off = self._offsets()
        o = np.asarray(obs)
        return np.concatenate([o[..., off["full_clearance"]], o[..., off["half_clearance"]],
                               o[..., off["stay_clearance"]]], axis=-1) * CLEARANCE_SCALE_M

    def map_free(self, obs: np.ndarray) -> np.ndarray:
        """Which actions keep the robot's disc off the map, (..., 2n + 1) (the stay always does)."""
        o = np.asarray(obs)
        ray = o[..., self._offsets()["ray"]] * self.ray_max_m
        eps = 1e-6
        l_m = self.task.step_length_m
        return np.concatenate([ray >= l_m - eps, ray >= 0.5 * l_m - eps, np.ones(o.shape[:-1] + (1,), bool)], axis=-1)

    def safe_mask(self, obs: np.ndarray, intimate_m: float = SHIELD_M) -> np.ndarray:
        """Actions that keep the robot off the map and at least ``intimate_m`` from every person
        during the move (bool, shape (..., 2n + 1)).

        :param obs: observations from :meth:`build`, shape (size,) or (batch, size)
        :param intimate_m: the shield's distance (m)
        """
        return self.map_free(obs) & (self.clearances_m(obs) >= intimate_m)

    def listed_persons(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The listed persons of observations (..., size), in the reference frame: whether each
        slot holds one (..., k), their positions relative to the robot (m) and their velocities
        (m/s), both (..., k, 2)."""
        o = np.asarray(obs, dtype=np.float64)
        persons = o[..., self._offsets()["persons"]].reshape(o.shape[:-1] + (self.nearest_persons,
                                                                             self.PERSON_FEATURES))
        return (persons[..., 4] > 0.5, persons[..., 0:2] * self.person_range_m,
                persons[..., 2:4] * PERSON_SPEED_SCALE_MPS)

    def fallback_scores(self, obs: np.ndarray) -> np.ndarray:
        """Where no action is safe, the shield takes the highest of these: the person clearance
        of the moves that keep off the map (the others score below every one of them), ties
        broken toward the move that ends farthest from the nearest listed person, then toward
        the goal.

        A robot already within the shield's distance has the same clearance (its start) for every
        move; the end distance then makes it step away rather than stay.
        """
        o = np.asarray(obs, dtype=np.float64)
        present, pos, vel = self.listed_persons(o)
        after = pos + self.task.step_time_s * vel  # (..., k, 2)
        gap = np.linalg.norm(after[..., None, :, :] - self.moves_m()[:, None, :], axis=-1)  # (..., A, k)
        end_m = np.min(np.where(present[..., None, :], gap, self.person_range_m), axis=-1)
        progress = o[..., self._offsets()["progress"]]
        gain = np.concatenate([progress, 0.5 * progress, np.zeros(o.shape[:-1] + (1,))], axis=-1)
        score = (self.clearances_m(obs) + FALLBACK_END_WEIGHT * np.minimum(end_m, self.person_range_m)
                 + FALLBACK_PROGRESS_WEIGHT * gain)
        return np.where(self.map_free(obs), score, -1.0)

    def mirror_index(self) -> np.ndarray:
        """The permutation that reflects an observation across the reference heading.

        Reflecting the world (map, persons with their yaw and velocity, goal) across the line
        through the robot along relative heading 0 maps relative heading j to -j; the SLM is
        symmetric under that reflection, so the reflected scene's observation is this permutation
        of the original's, with the signed entries of :meth:`mirror_sign` negated.

        :return: integer indices of shape (size,): ``mirrored = obs[..., idx] * sign``
        """
        n, k, off = self.task.n_headings, self.n_probes, self._offsets()
        flip = (-np.arange(n)) % n
        idx = np.arange(self.size)
        for name in ("progress", "ray", "full_clearance", "half_clearance"):
            idx[off[name]] = off[name].start + flip
        idx[off["discomfort"]] = off["discomfort"].start + (flip[:, None] * k + np.arange(k)[None, :]).ravel()
        return idx

    def mirror_sign(self) -> np.ndarray:
        """The signs of :meth:`mirror_index`: -1 on the residual angle, the goal offset and the
        persons' lateral position and velocity, +1 elsewhere."""
        off = self._offsets()
        sign = np.ones(self.size, dtype=np.float32)
        sign[off["scalars"].start + 2: off["scalars"].stop] = -1.0
        persons = np.arange(off["persons"].start, off["persons"].stop).reshape(-1, self.PERSON_FEATURES)
        sign[persons[:, 1]] = -1.0
        sign[persons[:, 3]] = -1.0
        return sign

    def mirror(self, obs: np.ndarray) -> np.ndarray:
        """Observations (..., size) of the reflected scenes (:meth:`mirror_index`)."""
        return (np.asarray(obs)[..., self.mirror_index()] * self.mirror_sign()).astype(np.float32)

    def mirror_actions(self, actions: np.ndarray) -> np.ndarray:
        """The reflected scenes' actions: heading j to -j for full and half steps; the stay stays."""
        n = self.task.n_headings
        a = np.asarray(actions)
        steps = a < 2 * n
        return np.where(steps, (a // n) * n + (-(a % n)) % n, a)

    def moves_m(self) -> np.ndarray:
        """Each action's displacement (m) in the observation's reference frame (heading 0 along
        +x), shape (2n + 1, 2): the full steps, the half steps, the stay (read-only)."""
        return self._move_table

    @cached_property
    def _move_table(self) -> np.ndarray:
        return self._headings(0)[2]

    def recoverable_mask(self, obs: np.ndarray, intimate_m: float = SHIELD_M,
                         gaps: WalkerGaps | None = None) -> np.ndarray:
        """Actions after which some move keeps at least ``intimate_m`` from every listed person during
        the following step too, the persons walking on at their velocities (bool, (..., 2n + 1)).

        A move can be safe for its own step and still lead where every next move meets someone (two
        walkers closing in); this looks one step further. It knows only the listed persons and not
        the map beyond the current position, so it is a filter on top of :meth:`safe_mask`.

        :param gaps: :meth:`walker_gaps_m` of ``obs``, when already at hand
        """
        g = gaps if gaps is not None else self.walker_gaps_m(obs, hold_steps=1)
        need = np.full(g.speed.shape, float(intimate_m))
        # a next move clears everyone iff its smallest room (a gap less the distance) is >= 0
        return _best_worst_room(g._replace(held=g.once), need, need, self.person_range_m) >= 0.0

    def walker_gaps_m(self, obs: np.ndarray, hold_steps: int = 3) -> WalkerGaps:
        """The closest approaches (m) to each listed person, the persons walking on at their
        velocities: during each action, during each next move after it, and during each next move
        held for ``hold_steps`` steps (:class:`WalkerGaps`).

        :param obs: observations from :meth:`build`, shape (size,) or (batch, size)
        :param hold_steps: how many steps the held next move lasts, >= 1
        """
        if int(hold_steps) != hold_steps or hold_steps < 1:
            raise ValueError(f"hold_steps must be an integer >= 1, got {hold_steps!r}")
        present, pos, vel = self.listed_persons(np.asarray(obs, dtype=np.float64))
        moves = self.moves_m()
        lead = pos.shape[:-2]
        k = pos.shape[-2]
        a = len(moves)
        first = np.empty((math.prod(lead), a, k))
        once = np.empty((math.prod(lead), a, a, k))
        held = once if hold_steps == 1 else np.empty_like(once)
        _lookahead_gaps(np.ascontiguousarray(pos.reshape(-1, k, 2)), np.ascontiguousarray(vel.reshape(-1, k, 2)),
                        moves, float(self.task.step_time_s), float(int(hold_steps)), first, once, held,
                        hold_steps != 1)
        once = once.reshape(lead + (a, a, k))
        held = once if hold_steps == 1 else held.reshape(lead + (a, a, k))
        speed = np.sqrt(vel[..., 0] * vel[..., 0] + vel[..., 1] * vel[..., 1])
        return WalkerGaps(present, speed, first.reshape(lead + (a, k)), once, held)

    def walker_slack_m(self, obs: np.ndarray, intimate_m: float = SHIELD_M, margin_s: float = 0.0,
                       hold_steps: int = 3, hold_margin_s: float = 0.0,
                       gaps: WalkerGaps | None = None) -> tuple[np.ndarray, np.ndarray]:
        """How much room each action leaves the listed persons, walking on at their velocities.

        A person walking at speed ``v`` (m/s) asks for ``intimate_m + margin_s * v`` (m): the faster
        they walk, the farther a wrong guess of their path carries them. For each action ``a``:

        - the first slack: the smallest gap (m) to anyone during ``a``, less that distance;
        - the lookahead slack: after ``a``, the best next move ``b``'s smallest room both over one
          step of ``b`` and over ``b`` held for ``hold_steps`` steps, where the held one asks a
          further ``hold_margin_s * v``. Negative where every way on comes too close.

        Standing persons ask only ``intimate_m`` and never close in, so for a move that is safe
        against them (first slack >= 0) the stay that follows keeps the lookahead slack >= 0.

        :param obs: observations from :meth:`build`, shape (size,) or (batch, size)
        :param intimate_m: the shield's distance (m)
        :param margin_s: extra distance per unit of a person's speed (s)
        :param hold_steps: how many steps the held next move lasts, >= 1
        :param hold_margin_s: the held move's further distance per unit of speed (s)
        :param gaps: :meth:`walker_gaps_m` of ``obs`` for ``hold_steps``, when already at hand
        :return: (first slack, lookahead slack), each (..., 2n + 1) in m; with no listed person
            both are ``person_range_m``
        """
        g = gaps if gaps is not None else self.walker_gaps_m(obs, hold_steps)
        need = intimate_m + margin_s * g.speed  # (..., k)
        held_need = need + hold_margin_s * g.speed
        room = self.person_range_m
        first_slack = np.min(np.where(g.present[..., None, :], g.first - need[..., None, :], room), axis=-1)
        return first_slack, _best_worst_room(g, need, held_need, room)

    def similarity(self, spread_m: float = 0.25) -> np.ndarray:
        """How alike two actions' moves are, ``exp(-|d_a - d_b|^2 / (2 spread^2))``, shape (2n + 1, 2n + 1)."""
        moves = self.moves_m()
        diff = moves[:, None, :] - moves[None, :, :]
        return np.exp(-np.sum(diff * diff, axis=-1) / (2.0 * spread_m**2))


@njit(cache=True, inline="always")
def _segment_gap_m(sx: float, sy: float, dx: float, dy: float) -> float:
    """Smallest norm of ``(sx, sy) + s (dx, dy)`` over s in [0, 1]: the closest approach (m) of
    two points moving at constant velocity, given their offset at the start and its change."""
    dd = dx * dx + dy * dy
    s = -(sx * dx + sy * dy) / (dd if dd > 0 else 1.0)
    s = min(max(s, 0.0), 1.0)
    ex = sx + s * dx
    ey = sy + s * dy
    return math.sqrt(ex * ex + ey * ey)


@njit(cache=True)
def _lookahead_gaps(pos: np.ndarray, vel: np.ndarray, moves: np.ndarray, step_time_s: float, hold_steps: float,
                    first: np.ndarray, once: np.ndarray, held: np.ndarray, separate: bool) -> None:
    """Fill ``first`` (N, A, k), ``once`` and ``held`` (N, A, B, k) of
    :meth:`GeneralistObservation.walker_gaps_m` from the listed persons' positions and velocities
    (N, k, 2) and the moves (A, 2): during move a the offset ``pos`` changes by ``t vel - move_a``;
    after it a person is at ``pos + t vel - move_a``, and over next move b the offset changes by
    ``t vel - move_b``, or ``hold_steps`` times that when held (filled only when ``separate``)."""
    n_obs, k = pos.shape[0], pos.shape[1]
    n_moves = moves.shape[0]
    for n in range(n_obs):
        for j in range(k):
            wx = step_time_s * vel[n, j, 0]
            wy = step_time_s * vel[n, j, 1]
            for a in range(n_moves):
                first[n, a, j] = _segment_gap_m(pos[n, j, 0], pos[n, j, 1], wx - moves[a, 0], wy - moves[a, 1])
                sx = pos[n, j, 0] + wx - moves[a, 0]
                sy = pos[n, j, 1] + wy - moves[a, 1]
                for b in range(n_moves):
                    dx = wx - moves[b, 0]
                    dy = wy - moves[b, 1]
                    once[n, a, b, j] = _segment_gap_m(sx, sy, dx, dy)
                    if separate:
                        held[n, a, b, j] = _segment_gap_m(sx, sy, hold_steps * dx, hold_steps * dy)


@njit(cache=True)
def _worst_room(once: np.ndarray, held: np.ndarray, present: np.ndarray, need: np.ndarray, held_need: np.ndarray,
                room: float, out: np.ndarray) -> None:
    for n in range(once.shape[0]):
        for a in range(once.shape[1]):
            best = -np.inf
            for b in range(once.shape[2]):
                worst = room
                for j in range(once.shape[3]):
                    if present[n, j]:
                        worst = min(worst, once[n, a, b, j] - need[n, j], held[n, a, b, j] - held_need[n, j])
                best = max(best, worst)
            out[n, a] = best


def _best_worst_room(g: WalkerGaps, need: np.ndarray, held_need: np.ndarray, room: float) -> np.ndarray:
    """For each action a, the best next move's smallest room over the present persons: max over b
    of min over j of ``min(once - need_j, held - held_need_j)`` (``room`` when nobody is listed),
    shape (..., A)."""
    lead, (a, b, k) = g.once.shape[:-3], g.once.shape[-3:]
    out = np.empty((math.prod(lead), a))
    flat = (-1, a, b, k)
    def rows(x: np.ndarray, dtype: Any = None) -> np.ndarray:
        return np.ascontiguousarray(np.reshape(x, (-1, k)), dtype=dtype)

    _worst_room(np.ascontiguousarray(g.once.reshape(flat)), np.ascontiguousarray(g.held.reshape(flat)),
                rows(g.present), rows(need, np.float64), rows(held_need, np.float64), float(room), out)
    return out.reshape(lead + (a,))


def _as_moving(persons: Any) -> np.ndarray:
    """Persons as (k, 5): x, y, yaw, vx, vy (a (k, 3) array stands still)."""
    arr = np.asarray(persons, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 5))
    arr = arr.reshape(len(arr), -1)
    if arr.shape[1] >= 5:
        return arr[:, :5]
    return np.concatenate([arr[:, :3], np.zeros((len(arr), 2))], axis=1)
