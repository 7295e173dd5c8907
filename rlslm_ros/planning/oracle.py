"""The SLM-optimal reference planner (the "oracle").

It searches the environment's own moves: from the start, each step moves l =
``task.step_length_m`` along one of ``task.n_headings`` headings 2*pi*k/n (``actions="lattice"``,
the paper's 20 actions), or, with ``actions="generalist"``, also half a step along each or not
at all (the stay: the generalist's 41 actions). The episode ends at the first position within l
of the goal (docs/design.md sections 1 and 3). The environment
(:class:`rlslm_ros.core.env.SocialNavEnv`) pays each non-terminal step
``(D_{t-1} - D_t)/l - alpha - sigma * R_s(p_t, yaw_t)`` and the terminal step only +C, so the
undiscounted return of a successful episode of T steps is::

    D_0/l + C - (alpha*(T-1) + sigma * sum_{t<T} R_s(p_t, yaw_t) + D_{T-1}/l)

because the progress terms telescope (D the geodesic distance around the map's walls, the
straight line in free space). D_0/l and C are constants of the scenario, so the oracle
minimises the bracket exactly: energy and discomfort of every step but the last, plus the
remainder D_{T-1}/l of the position from which the final step enters the goal disc. R_s is
evaluated at each new position with the yaw of the last move, against the persons where they
are at that step's end, as the environment charges it. A move whose swept disc touches the map
is never taken (the final step's neither), nor, when person collisions count, one that comes
closer to a person than the robot's and the person's radii plus ``collision_margin_m``; episodes
longer than ``task.max_steps`` steps are pruned.

Walking persons (``persons_track``: their positions at every step time) make it a search in
space and time: a state is a position bin *and* its step count, and the stay becomes useful. The
track is the crowd's future as the crowd itself moves, which a teacher may know in advance.

The search is A* over positions binned into squares of ``bin_m`` (3 cm by default): the first,
cheapest arrival in a bin (per step count, with walking persons) claims it, keeps its exact
position and is the only one expanded from there. That pruning is the one approximation; the
returned path is exact and its cost and return are recomputed on it exactly. The goal is a
single sink state reached by any step into the goal disc. The heuristic, for a position at
x = D/l step lengths from the goal, is ``min over m >= floor(x) - 1 of alpha*m + max(x - m, 0)``:
at least ``floor(x)`` more steps are needed (no move shortens D by more than l, D being
1-Lipschitz), all charged but the last, and the remainder is at least ``x - m`` after m charged
steps. It is admissible and consistent, so the first time the sink leaves the queue its path is
optimal over the binned graph. The search loop is compiled with numba.

:attr:`OracleResult.cost` is the cost of the path (:func:`rlslm_ros.core.metrics.path_cost`),
``alpha * steps + sigma * discomfort`` over all steps.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, types
from numba.typed import Dict

from rlslm_ros.core.metrics import discomfort_per_person, episode_return
from rlslm_ros.core.params import PAPER_SIGMA, SLMParams, TaskParams
from rlslm_ros.core.scenario import Scenario
from rlslm_ros.core.slm import faced_discomfort, facing_rows, kernel_array
from rlslm_ros.core.world import CLEARANCE_TOLERANCE_M, GEODESIC_SLACK_M, MapError, clearance_at, segment_free

__all__ = ["OracleResult", "plan_oracle", "DEFAULT_BIN_M", "DEFAULT_TIMED_BIN_M", "DEFAULT_TIME_BIN_STEPS",
           "ORACLE_ACTIONS", "action_moves"]

# 3 cm: on every scene we tried, 2 cm and 1 cm bins found the same return (5 cm lost up to 0.3).
DEFAULT_BIN_M = 0.03
# Among walking persons a state is a bin and a step count, so the space is far larger: 5 cm bins,
# and arrivals in one bin within 3 steps of each other share it. On the walking scenes we tried,
# sharing found the same return as 5 cm bins per step count (where that search ended at all).
DEFAULT_TIMED_BIN_M = 0.05
DEFAULT_TIME_BIN_STEPS = 3
ORACLE_ACTIONS = ("lattice", "generalist")
# The oracle keeps this much farther from persons than the collision distance (m): the crowd's
# own motion within a step is piecewise linear, the oracle's check linear between step times.
COLLISION_MARGIN_M = 0.05
# Without a map, the search bounds extend this far around the scene's points, and at least this
# fraction of the start-goal distance (m, -).
FREE_MARGIN_M = 6.0
FREE_MARGIN_SHARE = 0.5


@dataclass(frozen=True)
class OracleResult:
    """The oracle's plan.

    :param path: positions (m), shape (steps + 1, 2), from the start to the first position
        within l of the goal
    :param actions: heading indices of the moves, shape (steps,): action k means yaw
        2*pi*k/n_headings; -1 for a stay
    :param lengths: each move's length (m), shape (steps,): l, l/2, or 0 for a stay
    :param cost: alpha * steps + sigma * discomfort over all steps. The oracle maximises the
        environment's return, which does not charge the terminal step, so this is the floor of a
        policy's cost up to that one step's energy and discomfort
    :param discomfort: sum over steps of R_s at the new position and step yaw
    :param steps: number of steps
    :param return_: the undiscounted episode return the environment pays, incl. +C and progress
    :param success: False only when no path exists within the step limit (then path is the
        start alone and cost/return are those of a failure)
    :param sigma: the sigma planned for
    :param expanded: number of states expanded by the search
    """

    path: np.ndarray
    actions: np.ndarray
    cost: float
    discomfort: float
    steps: int
    return_: float
    success: bool
    sigma: float
    expanded: int
    lengths: np.ndarray | None = None


def action_moves(task: TaskParams, actions: str) -> tuple[np.ndarray, np.ndarray]:
    """(length (m), heading index or -1 for the stay) of each action of the set, in the
    environment's action order: the full steps, then (``generalist``) the half steps and the stay."""
    n = task.n_headings
    if actions == "lattice":
        return np.full(n, task.step_length_m), np.arange(n, dtype=np.int64)
    if actions == "generalist":
        lengths = np.concatenate([np.full(n, task.step_length_m), np.full(n, 0.5 * task.step_length_m), [0.0]])
        return lengths, np.concatenate([np.arange(n), np.arange(n), [-1]]).astype(np.int64)
    raise ValueError(f"actions must be one of {', '.join(ORACLE_ACTIONS)}, got {actions!r}")


@njit(cache=True)
def _heuristic(d_over_l: float, alpha: float) -> float:
    """Lower bound on the remaining objective from x = D/l step lengths (module docstring)."""
    whole = math.floor(d_over_l)
    best = np.inf
    for m in range(max(whole - 1, 0), whole + 2):
        best = min(best, alpha * m + max(d_over_l - m, 0.0))
    return best


@njit(cache=True)
def _geodesic(x: float, y: float, gx: float, gy: float, grid: np.ndarray, ox: float, oy: float, c: float,
              s: float, res: float, off: float, slack: float) -> float:
    """D at (x, y): the straight line, or max(straight, the marched field - slack) (rlslm_ros.core.world)."""
    straight = math.hypot(gx - x, gy - y)
    if grid.shape[0] < 2:
        return straight
    dx = x - ox
    dy = y - oy
    u = (c * dx + s * dy) / res + off
    v = (-s * dx + c * dy) / res + off
    h, w = grid.shape
    if u < 0.0 or v < 0.0 or u > w - 1.0 or v > h - 1.0:
        return np.inf
    i0 = min(int(math.floor(u)), w - 2)
    j0 = min(int(math.floor(v)), h - 2)
    fx = u - i0
    fy = v - j0
    a = grid[j0, i0]
    b = grid[j0, i0 + 1]
    cc = grid[j0 + 1, i0]
    d = grid[j0 + 1, i0 + 1]
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(cc) and math.isfinite(d)):
        return np.inf
    marched = (1 - fx) * (1 - fy) * a + fx * (1 - fy) * b + (1 - fx) * fy * cc + fx * fy * d
    return max(straight, marched - slack)


@njit(cache=True)
def _person_clear(x0: float, y0: float, x1: float, y1: float, track: np.ndarray, t0: int, limit: float) -> bool:
    """Whether the robot moving linearly from (x0, y0) to (x1, y1) keeps at least ``limit`` from
    every person moving linearly from its position at step t0 to the next."""
    last = track.shape[0] - 1
    a = min(t0, last)
    b = min(t0 + 1, last)
    for k in range(track.shape[1]):
        rx0 = track[a, k, 0] - x0
        ry0 = track[a, k, 1] - y0
        dx = (track[b, k, 0] - x1) - rx0
        dy = (track[b, k, 1] - y1) - ry0
        dd = dx * dx + dy * dy
        t = 0.0
        if dd > 0.0:
            t = min(max(-(rx0 * dx + ry0 * dy) / dd, 0.0), 1.0)
        ex = rx0 + t * dx
        ey = ry0 + t * dy
        if ex * ex + ey * ey < limit * limit:
            return False
    return True


@njit(cache=True)
def _search(start_x, start_y, goal_x, goal_y, bounds, track, timed, consts, lengths, heading_ids, n_headings,
            step_m, alpha, sigma, bin_m, max_steps, map_on, sdf, near_j, near_i, blocked, mox, moy, mc, ms, mres,
            radius, geo, gox, goy, gc, gs, gres, goff, slack, persons_on, collide_m, max_expansions, time_bin, weight):
    """A* over binned positions (and step counts, when ``timed``).

    ``track`` holds the persons at each step time as :func:`~rlslm_ros.core.slm.facing_rows`:
    x, y, cos yaw, sin yaw.

    :return: (found, node of the last state before the goal step, its goal action, parent and
        action arrays of the nodes, x, y, expanded)
    """
    xmin, ymin, xmax, ymax = bounds[0], bounds[1], bounds[2], bounds[3]
    nx = int(math.floor((xmax - xmin) / bin_m)) + 1
    ny = int(math.floor((ymax - ymin) / bin_m)) + 1
    n_actions = lengths.shape[0]
    hx = np.empty(n_headings)
    hy = np.empty(n_headings)
    for k in range(n_headings):
        hx[k] = math.cos(2.0 * math.pi * k / n_headings)
        hy[k] = math.sin(2.0 * math.pi * k / n_headings)
    # node storage, grown as needed
    cap = 1024
    node_x = np.empty(cap)
    node_y = np.empty(cap)
    node_g = np.empty(cap)
    node_depth = np.empty(cap, dtype=np.int64)
    node_parent = np.empty(cap, dtype=np.int64)
    node_action = np.empty(cap, dtype=np.int64)
    node_hx = np.empty(cap)
    node_hy = np.empty(cap)
    node_closed = np.zeros(cap, dtype=np.bool_)
    # bins -> node ids: a dense array among standing persons, a hash map over (bin, step count) else
    dense = np.full(1 if timed else nx * ny, -1, dtype=np.int64)
    index = Dict.empty(key_type=types.int64, value_type=types.int64)
    n_nodes = 1
    node_x[0] = start_x
    node_y[0] = start_y
    node_g[0] = 0.0
    node_depth[0] = 0
    node_parent[0] = -1
    node_action[0] = -1
    gx0 = goal_x - start_x
    gy0 = goal_y - start_y
    gn = math.hypot(gx0, gy0)
    node_hx[0] = gx0 / gn if gn > 0 else 1.0
    node_hy[0] = gy0 / gn if gn > 0 else 0.0
    depth_span = max_steps + 2
    b0 = min(max(int((start_y - ymin) / bin_m), 0), ny - 1) * nx + min(max(int((start_x - xmin) / bin_m), 0), nx - 1)
    if timed:
        index[b0 * depth_span] = 0
    else:
        dense[b0] = 0
    sink = -2  # the goal state: one node id no real node has
    sink_best = np.inf
    sink_parent = -1
    sink_action = -1
    d0 = _geodesic(start_x, start_y, goal_x, goal_y, geo, gox, goy, gc, gs, gres, goff, slack) / step_m
    heap = [(weight * _heuristic(d0, alpha), 0.0, np.int64(0))]
    expanded = 0
    while len(heap) > 0:
        entry = heapq.heappop(heap)
        node = entry[2]
        if node == sink:
            return True, sink_parent, sink_action, node_parent[:n_nodes], node_action[:n_nodes], node_x[:n_nodes], \
                node_y[:n_nodes], expanded
        if node_closed[node]:
            continue
        node_closed[node] = True
        expanded += 1
        if max_expansions > 0 and expanded > max_expansions:
            break
        depth = node_depth[node] + 1  # the step count after one more step
        if depth > max_steps:
            continue
        x = node_x[node]
        y = node_y[node]
        g = node_g[node]
        d_here = _geodesic(x, y, goal_x, goal_y, geo, gox, goy, gc, gs, gres, goff, slack) / step_m
        free_here = np.inf
        if map_on:
            free_here = clearance_at(x, y, sdf, near_j, near_i, blocked, mox, moy, mc, ms, mres)
        for a in range(n_actions):
            length = lengths[a]
            k = heading_ids[a]
            if k >= 0:
                x2 = x + length * hx[k]
                y2 = y + length * hy[k]
                ux = hx[k]
                uy = hy[k]
            else:
                if not timed:
                    continue  # a stay never pays among standing persons
                x2 = x
                y2 = y
                ux = node_hx[node]
                uy = node_hy[node]
            if x2 < xmin or x2 > xmax or y2 < ymin or y2 > ymax:
                continue
            if map_on and free_here < radius + length:  # else the whole move is clear (1-Lipschitz)
                if not segment_free(x, y, x2, y2, radius, sdf, near_j, near_i, blocked, mox, moy, mc, ms, mres):
                    continue
            if persons_on and not _person_clear(x, y, x2, y2, track, depth - 1, collide_m):
                continue
            if math.hypot(goal_x - x2, goal_y - y2) < step_m:
                # The terminal step: charged nothing; the objective ends with D_{T-1}/l.
                total = g + d_here
                if total < sink_best:
                    sink_best = total
                    sink_parent = node
                    sink_action = a
                    heapq.heappush(heap, (total, -g, np.int64(sink)))
                continue
            if depth >= max_steps:
                continue  # a non-goal step at the limit is truncated: never optimal
            d2 = _geodesic(x2, y2, goal_x, goal_y, geo, gox, goy, gc, gs, gres, goff, slack) / step_m
            if not math.isfinite(d2):
                continue
            b2 = min(int((y2 - ymin) / bin_m), ny - 1) * nx + min(int((x2 - xmin) / bin_m), nx - 1)
            key = b2 * depth_span + depth // time_bin if timed else b2
            other = -1
            if timed:
                if key in index:
                    other = index[key]
            else:
                other = dense[key]
            if other >= 0 and node_closed[other]:
                continue
            g2 = g + alpha
            if sigma != 0.0:
                t = min(depth, track.shape[0] - 1)
                g2 += sigma * faced_discomfort(x2, y2, ux, uy, track[t], consts)
            if other >= 0:
                if g2 >= node_g[other]:
                    continue
                target = other
            else:
                if n_nodes >= cap - 1:
                    cap *= 2
                    node_x = _grow(node_x, cap)
                    node_y = _grow(node_y, cap)
                    node_g = _grow(node_g, cap)
                    node_depth = _grow_int(node_depth, cap)
                    node_parent = _grow_int(node_parent, cap)
                    node_action = _grow_int(node_action, cap)
                    node_hx = _grow(node_hx, cap)
                    node_hy = _grow(node_hy, cap)
                    node_closed = _grow_bool(node_closed, cap)
                target = n_nodes
                n_nodes += 1
                if timed:
                    index[key] = target
                else:
                    dense[key] = target
            node_x[target] = x2
            node_y[target] = y2
            node_g[target] = g2
            node_depth[target] = depth
            node_parent[target] = node
            node_action[target] = a
            node_hx[target] = ux
            node_hy[target] = uy
            node_closed[target] = False
            heapq.heappush(heap, (g2 + weight * _heuristic(d2, alpha), -g2, np.int64(target)))
    return False, sink_parent, sink_action, node_parent[:n_nodes], node_action[:n_nodes], node_x[:n_nodes], \
        node_y[:n_nodes], expanded


@njit(cache=True)
def _grow(arr: np.ndarray, cap: int) -> np.ndarray:
    out = np.empty(cap)
    out[: arr.shape[0]] = arr
    return out


@njit(cache=True)
def _grow_int(arr: np.ndarray, cap: int) -> np.ndarray:
    out = np.empty(cap, dtype=np.int64)
    out[: arr.shape[0]] = arr
    return out


@njit(cache=True)
def _grow_bool(arr: np.ndarray, cap: int) -> np.ndarray:
    out = np.zeros(cap, dtype=np.bool_)
    out[: arr.shape[0]] = arr
    return out


def _search_bounds(scenario: Scenario) -> np.ndarray:
    if scenario.static_map is not None:
        return np.array(scenario.static_map.bounds(), dtype=np.float64)
    xmin, ymin, xmax, ymax = scenario.bounds()
    margin = max(FREE_MARGIN_M, FREE_MARGIN_SHARE * scenario.straight_distance_m)
    return np.array([xmin - margin, ymin - margin, xmax + margin, ymax + margin], dtype=np.float64)


def plan_oracle(
    scenario: Scenario,
    sigma: float = PAPER_SIGMA,
    task: TaskParams = TaskParams(),
    params: SLMParams = SLMParams(),
    bin_m: float | None = None,
    actions: str = "lattice",
    persons_track: Any = None,
    person_collisions: bool | None = None,
    start_xy: Any = None,
    max_expansions: int = 0,
    collision_margin_m: float = COLLISION_MARGIN_M,
    time_bin_steps: int | None = None,
    heuristic_weight: float = 1.0,
) -> OracleResult:
    """The path that maximises the undiscounted episode return (module docstring).

    :param scenario: start, goal, persons and map
    :param sigma: weight of the social discomfort, >= 0
    :param task: step length l (m), headings, alpha, C, the step limit and the radii
    :param params: SLM constants (an ablation variant plans under that variant)
    :param bin_m: side of the position bins (m), > 0; smaller is closer to optimal and slower.
        None: :data:`DEFAULT_BIN_M`, or :data:`DEFAULT_TIMED_BIN_M` among walking persons
    :param actions: ``"lattice"`` (the paper's 20 full steps) or ``"generalist"`` (41: full and
        half steps, and the stay)
    :param persons_track: the persons' (x, y, yaw) at every step time from the start, shape
        (T, k, 3); None: the scenario's persons stand still. After T - 1 steps the last row holds.
    :param person_collisions: whether moves may not touch a person (default: with the generalist's
        actions, as its environment ends such an episode)
    :param start_xy: plan from here instead of the scenario's start (m)
    :param max_expansions: give up after this many expansions (0: never)
    :param collision_margin_m: extra distance kept from persons (m)
    :param time_bin_steps: among walking persons, arrivals in one bin whose step counts fall in the
        same block of this many steps share the bin (None: :data:`DEFAULT_TIME_BIN_STEPS`; 1: every
        step count has its own)
    :param heuristic_weight: the A* heuristic is multiplied by this (1: optimal over the bins; more
        is faster and at most that factor worse)
    :return: the plan, with cost and return recomputed exactly on the path
    :raises ValueError: on a negative or non-finite sigma, a non-positive bin size, an unknown
        action set, or a start or goal inside a wall
    """
    if not (math.isfinite(sigma) and sigma >= 0.0):
        raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
    timed = persons_track is not None
    if bin_m is None:
        bin_m = DEFAULT_TIMED_BIN_M if timed else DEFAULT_BIN_M
    if time_bin_steps is None:
        time_bin_steps = DEFAULT_TIME_BIN_STEPS if timed else 1
    if isinstance(time_bin_steps, bool) or int(time_bin_steps) != time_bin_steps or time_bin_steps < 1:
        raise ValueError(f"time_bin_steps must be an integer >= 1, got {time_bin_steps!r}")
    if not (math.isfinite(heuristic_weight) and heuristic_weight >= 1.0):
        raise ValueError(f"heuristic_weight must be a finite number >= 1, got {heuristic_weight!r}")
    if not (math.isfinite(bin_m) and bin_m > 0.0):
        raise ValueError(f"bin_m must be a finite number > 0, got {bin_m!r}")
    lengths, heading_ids = action_moves(task, actions)
    start = np.asarray(scenario.start if start_xy is None else start_xy, dtype=np.float64).reshape(2)
    world = scenario.static_map
    radius = task.robot_radius_m
    for label, xy in (("start", start), ("goal", np.asarray(scenario.goal, dtype=np.float64))):
        if not np.all(np.isfinite(xy)):
            raise ValueError(f"scenario {scenario.name!r}: {label} {list(xy)} is not a finite point")
        if world is not None and float(world.clearance_m(xy)) < radius - CLEARANCE_TOLERANCE_M:
            raise ValueError(f"scenario {scenario.name!r}: {label} {list(xy)} is inside a wall or closer to one "
                             f"than the robot's radius {radius:g} m")
    try:
        geodesic = scenario.geodesic(task)
    except MapError as exc:
        raise ValueError(f"scenario {scenario.name!r}: {exc}") from None
    if timed:
        track = np.ascontiguousarray(np.asarray(persons_track, dtype=np.float64)[:, :, :3])
    else:
        track = np.ascontiguousarray(scenario.persons_array()[None, :, :])
    if track.shape[1] == 0:
        track = np.zeros((track.shape[0], 0, 3))
    persons_on = (actions == "generalist") if person_collisions is None else bool(person_collisions)
    persons_on = persons_on and track.shape[1] > 0
    if world is not None:
        sdf, near_j, near_i, blocked, mox, moy, mc, ms, mres = world.kernel_tables()
    else:
        sdf = np.zeros((2, 2))
        near_j = near_i = np.zeros((2, 2), dtype=np.int32)
        blocked = np.zeros((2, 2), dtype=np.bool_)
        mox = moy = ms = 0.0
        mc = mres = 1.0
    if geodesic.grid is not None and world is not None:
        geo = geodesic.grid
        gox, goy, gc, gs, gres, goff = geodesic.index_affine()
    else:
        geo = np.zeros((1, 1))
        gox = goy = gs = 0.0
        gc = gres = 1.0
        goff = 0.5
    found, last, goal_action, parent, action, pos_x, pos_y, expanded = _search(
        float(start[0]), float(start[1]), float(scenario.goal[0]), float(scenario.goal[1]),
        _search_bounds(scenario), facing_rows(track), timed, kernel_array(params), lengths, heading_ids,
        int(task.n_headings),
        float(task.step_length_m), float(task.alpha), float(sigma), float(bin_m), int(task.max_steps),
        world is not None, sdf, near_j, near_i, blocked, float(mox), float(moy), float(mc), float(ms), float(mres),
        float(radius), geo, float(gox), float(goy), float(gc), float(gs), float(gres), float(goff),
        float(GEODESIC_SLACK_M),
        persons_on, float(task.collision_distance_m + collision_margin_m), int(max_expansions),
        int(time_bin_steps), float(heuristic_weight),
    )
    if not found:
        path = start[None, :].copy()
        chosen = np.zeros(0, dtype=np.int64)
    else:
        chain = []
        b = int(last)
        while parent[b] >= 0:
            chain.append(b)
            b = int(parent[b])
        chain.reverse()
        chosen = np.append(action[chain], goal_action).astype(np.int64)
    step_lengths = lengths[chosen]
    heads = heading_ids[chosen]
    # Rebuild the positions from the moves so the path is exactly what the environment drives.
    path = [start.copy()]
    for length, k in zip(step_lengths, heads, strict=True):
        if k >= 0:
            yaw = task.heading_yaw_rad(int(k))
            path.append(path[-1] + length * np.array([math.cos(yaw), math.sin(yaw)]))
        else:
            path.append(path[-1].copy())
    path = np.asarray(path)
    steps = len(path) - 1
    planned = scenario if start_xy is None else _from(scenario, start)
    pp = None if not timed else _track_rows(track, steps + 1)
    disc = float(discomfort_per_person(path, planned, params, pp).sum())
    return OracleResult(
        path=path,
        actions=heads,
        cost=float(task.alpha * steps + sigma * disc),
        discomfort=disc,
        steps=steps,
        return_=episode_return(path, planned, sigma, task, params, resample=False, person_collisions=persons_on,
                               persons_path=pp),
        success=bool(found),
        sigma=float(sigma),
        expanded=int(expanded),
        lengths=step_lengths,
    )


def _track_rows(track: np.ndarray, n: int) -> np.ndarray:
    """The first n rows of a track, the last row repeated beyond its end."""
    rows = np.minimum(np.arange(n), track.shape[0] - 1)
    return track[rows]


def _from(scenario: Scenario, start: np.ndarray) -> Scenario:
    from dataclasses import replace

    return replace(scenario, start=(float(start[0]), float(start[1])), static_map=scenario.static_map)
