"""The comfort cost-to-go: the least cost of the way from any point to the goal (ROS-free).

A path's cost in the paper's task is ``alpha`` per step plus ``sigma`` times the discomfort R_s at
every pose it reaches. Over a grid around the robot, the goal and the standing persons, fast
marching (scikit-fmm) solves the eikonal equation whose cost per metre is
``(alpha + sigma R(x)) / l``, with R the comfort field of the standing persons facing the goal
(the costmap's default, docs/design.md section 2). The result, :class:`ComfortCostToGo`, is the
least cost of a way to the goal that keeps the robot's disc off the map and its centre farther
than the two radii from every person: in free space without persons it is ``alpha`` per step
length of the straight line.

It sees the whole scene where the actor's observation sees a few metres ahead, so it knows which
way round a group or a pillar is cheaper. It does not decide on its own: :class:`ComfortChoice`
says how the generalist uses it (among the moves its actor rates close to its best and its shield
allows, the one whose step cost plus the cost-to-go at its end is least).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from rlslm_ros.core.params import SLMParams, TaskParams, check_settings
from rlslm_ros.core.slm import comfort_field
from rlslm_ros.core.world import StaticMap

__all__ = ["ComfortChoice", "ComfortCostToGo"]

# The fast marching starts from a disc of this many cells around the goal (its zero contour must
# enclose a few cell centres).
SOURCE_RADIUS_CELLS = 1.5
# Unreachable cells next to reachable ones take their neighbour's value plus the distance, this
# many cells deep: a point between a reachable and a blocked cell centre still interpolates.
FILL_CELLS = 3.0


@dataclass(frozen=True)
class ComfortChoice:
    """How the generalist takes its moves from the comfort cost-to-go among standing persons.

    While nobody in view walks, the scene's crowd moves no one (a crowd model other than
    ``static`` may set persons at rest walking) and no detour is under way, the candidates are
    the moves the shield allows whose actor probability is at least ``share_of_best`` of the best
    allowed one's; the
    move taken is the candidate whose step cost (``alpha + sigma R_s`` at its end, facing along
    it; nothing for the step that reaches the goal) plus the cost-to-go at its end is least.

    :param share_of_best: the candidates' least probability, as a share of the best allowed
        move's (1: only the actor's own choice, so nothing changes)
    :param resolution_m: the cell of the cost-to-go's grid (m)
    :param margin_m: how far (m) the grid reaches beyond the robot, the goal and the persons
        (within the map, where there is one)
    :param max_cells: a larger grid is made coarser to about this many cells, which bounds the time
        of one fast marching (tens of ms)
    :param rebuild_m: a standing person that has moved more than this (m) since the cost-to-go was
        made (the nodes' tracks) makes it anew ...
    :param rebuild_rad: ... and so does one that has turned by more than this (rad)
    """

    share_of_best: float = 0.05
    resolution_m: float = 0.1
    margin_m: float = 4.0
    max_cells: int = 250_000
    rebuild_m: float = 0.25
    rebuild_rad: float = 0.35

    def __post_init__(self) -> None:
        check_settings(self, ("share_of_best", "resolution_m", "margin_m", "rebuild_m", "rebuild_rad"), (),
                       zero_allowed=False)
        if self.share_of_best > 1:
            raise ValueError(f"ComfortChoice.share_of_best must be at most 1, got {self.share_of_best!r}")
        if int(self.max_cells) != self.max_cells or self.max_cells < 16:
            raise ValueError(f"ComfortChoice.max_cells must be an integer >= 16, got {self.max_cells!r}")

    def cost_to_go(self, world: StaticMap | None, robot_xy: Any, goal_xy: Any, persons: Any, sigma: float,
                   task: TaskParams = TaskParams(), params: SLMParams = SLMParams()) -> ComfortCostToGo:
        """The cost-to-go for this scene, on a grid of these settings.

        :param world: the map; None: free space
        :param robot_xy: the robot (m), shape (2,)
        :param goal_xy: the goal (m), shape (2,)
        :param persons: the standing persons, (k, 3): x (m), y (m), yaw (rad)
        :param sigma: the weight of social comfort
        """
        return ComfortCostToGo(world, robot_xy, goal_xy, persons, sigma, task, params, self.resolution_m,
                               self.margin_m, self.max_cells)


class ComfortCostToGo:
    """The least cost (the task's reward units) of a way from a point to the goal (module docstring).

    :param world: the map; None: free space
    :param robot_xy: the robot (m), shape (2,): the grid covers it
    :param goal_xy: the goal (m), shape (2,)
    :param persons: the standing persons, (k, 3): x (m), y (m), yaw (rad)
    :param sigma: the weight of social comfort (>= 0)
    :param task: alpha, the step length and the radii
    :param params: the SLM constants of R
    :param resolution_m: the grid's cell (m), made coarser when the grid would exceed ``max_cells``
    :param margin_m: how far (m) the grid reaches beyond the robot, the goal and the persons
    :param max_cells: the most cells of the grid
    :raises ValueError: on a non-finite position or a negative sigma
    """

    def __init__(self, world: StaticMap | None, robot_xy: Any, goal_xy: Any, persons: Any, sigma: float,
                 task: TaskParams = TaskParams(), params: SLMParams = SLMParams(), resolution_m: float = 0.1,
                 margin_m: float = 4.0, max_cells: int = 250_000) -> None:
        import skfmm

        robot = np.asarray(robot_xy, dtype=np.float64).reshape(2)
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        people = np.asarray(persons, dtype=np.float64).reshape(-1, 3)
        if not (np.all(np.isfinite(robot)) and np.all(np.isfinite(goal)) and np.all(np.isfinite(people))):
            raise ValueError("the cost-to-go needs finite robot, goal and person poses")
        if not (math.isfinite(float(sigma)) and sigma >= 0):
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
        self.goal_xy = goal
        self.world = world
        points = np.vstack([robot, goal, people[:, :2]])
        low, high = points.min(axis=0) - margin_m, points.max(axis=0) + margin_m
        if world is not None:
            xmin, ymin, xmax, ymax = world.bounds()
            low = np.maximum(low, [xmin, ymin])
            high = np.maximum(np.minimum(high, [xmax, ymax]), low + resolution_m)
        res = float(resolution_m)
        cells = np.prod(np.ceil((high - low) / res) + 1)
        if cells > max_cells:
            res *= math.sqrt(cells / max_cells)
        self.resolution_m = res
        # the cell centres lie on a lattice through the goal, so the grid of a scene moved by a
        # quarter turn is the moved grid (the same cost-to-go, moved)
        # (the counts rounded first: a scene far from the origin must not gain a cell by rounding)
        below = np.ceil(np.round((goal - low) / res, 6)).astype(np.int64)
        above = np.ceil(np.round((high - goal) / res, 6)).astype(np.int64)
        self.xs = goal[0] + res * np.arange(-below[0], above[0] + 1)
        self.ys = goal[1] + res * np.arange(-below[1], above[1] + 1)
        gx, gy = np.meshgrid(self.xs, self.ys)
        grid = np.stack([gx, gy], axis=-1)
        per_m = 1.0 / task.step_length_m  # the cost of a metre (alpha units) where nobody minds
        self._alpha_per_m = task.alpha * per_m
        if len(people) and sigma > 0:
            social = comfort_field(self.xs, self.ys, people, face_point_xy=goal, params=params)
        else:
            social = np.zeros(gx.shape)
        # the marching's "time" is in metres of free walking: slowness 1 + sigma R / alpha
        speed = 1.0 / (1.0 + float(sigma) * social / task.alpha)
        blocked = np.zeros(gx.shape, dtype=bool)
        if world is not None:
            blocked |= world.clearance_m(grid) < task.robot_radius_m
        for x, y in people[:, :2]:
            blocked |= np.hypot(gx - x, gy - y) < task.collision_distance_m
        straight = np.hypot(gx - goal[0], gy - goal[1])
        r0 = SOURCE_RADIUS_CELLS * res
        source = straight <= r0
        phi = np.ma.MaskedArray(straight - r0, mask=blocked & ~source)
        metres = np.where(source, straight, np.inf)
        if source.any() and not blocked[~source].all():
            try:
                marched = skfmm.travel_time(phi, speed, dx=res, order=2)
            except ValueError:
                marched = None  # every cell around the goal is closed (a person at it): no way in
            if marched is not None:
                metres = np.where(np.ma.getmaskarray(marched), np.inf, np.abs(np.ma.getdata(marched)) + r0)
                metres = np.where(source, straight, metres)
        finite = np.isfinite(metres)
        if finite.any() and not finite.all():
            dist, (nj, ni) = ndimage.distance_transform_edt(~finite, return_indices=True)
            near = ~finite & (dist <= FILL_CELLS)
            metres[near] = metres[nj[near], ni[near]] + dist[near] * res
        self._metres = metres

    def covers(self, xy_m: Any) -> np.ndarray:
        """Whether points (m), shape (..., 2), lie within the grid."""
        xy = np.asarray(xy_m, dtype=np.float64)
        return ((xy[..., 0] >= self.xs[0]) & (xy[..., 0] <= self.xs[-1])
                & (xy[..., 1] >= self.ys[0]) & (xy[..., 1] <= self.ys[-1]))

    def cost(self, xy_m: Any) -> np.ndarray:
        """The cost-to-go (reward units: ``alpha`` per step length of free walking) at points (m),
        shape (..., 2), bilinear between cell centres; inf off the grid and where no way reaches
        the goal."""
        xy = np.asarray(xy_m, dtype=np.float64)
        u = (xy[..., 0] - self.xs[0]) / self.resolution_m
        v = (xy[..., 1] - self.ys[0]) / self.resolution_m
        h, w = self._metres.shape
        inside = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)
        i0 = np.clip(np.floor(u).astype(np.int64), 0, max(w - 2, 0))
        j0 = np.clip(np.floor(v).astype(np.int64), 0, max(h - 2, 0))
        i1, j1 = np.minimum(i0 + 1, w - 1), np.minimum(j0 + 1, h - 1)
        fu, fv = np.clip(u - i0, 0.0, 1.0), np.clip(v - j0, 0.0, 1.0)
        m = self._metres
        with np.errstate(invalid="ignore"):
            value = ((1 - fv) * ((1 - fu) * m[j0, i0] + fu * m[j0, i1])
                     + fv * ((1 - fu) * m[j1, i0] + fu * m[j1, i1]))
        value = np.where(inside & np.isfinite(value), value, np.inf)
        return value * self._alpha_per_m
