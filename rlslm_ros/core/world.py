"""The static world: an occupancy map, the robot's clearance in it, and the distance to a goal
around the walls (ROS-free).

A :class:`StaticMap` is an occupancy grid as ``nav_msgs/OccupancyGrid`` has it: ``data[j, i]``
is the cell of column i (along the map's +x) and row j (along its +y), values 0..100 and -1 for
unknown, row 0 at the origin, the origin pose (x, y, yaw) in the world frame. It comes from a
Nav2 map_server map (:meth:`StaticMap.from_yaml`, read as map_server reads it), from a message
(:meth:`StaticMap.from_occupancy_grid`), from shapes (:meth:`StaticMap.from_obstacles`: circles,
rotated rectangles, polygons and walls with a thickness), or it is a walled room
(:meth:`StaticMap.room`). No map at all (``None`` everywhere below) is unbounded free space.

For the robot, unknown cells and cells at or above ``occupied_min`` are *blocked*, and so is
everything outside the grid. The robot is a disc of ``robot_radius_m``: it collides with the map
where its centre's *clearance*, the distance to the nearest blocked cell (a square of the grid),
is below its radius. :meth:`StaticMap.clearance_m` interpolates a signed distance field that is
exact at the cell centres (negative inside blocked cells), so it is exact across any wall aligned
with the grid, the four walls of a room included.

:class:`GeodesicField` is the paper's distance to the goal D where walls are in the way: the
length of the shortest path that keeps the robot's disc off the blocked cells, by the fast
marching method (scikit-fmm, second order) on the cells where the disc fits. Near the goal's line
of sight, where the fast marching and the straight line agree to its numerical error, D is the
straight-line distance exactly: ``D = max(|p - goal|, D_fmm - GEODESIC_SLACK_M)``, a 1-Lipschitz
function, so that the progress term and the oracle's heuristic stay what they were in free space.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from scipy import ndimage

__all__ = [
    "MapError",
    "StaticMap",
    "clearance_at",
    "segment_free",
    "GeodesicField",
    "Obstacle",
    "obstacle_from_dict",
    "OCCUPIED_MIN",
    "MAX_MAP_CELLS",
    "GEODESIC_SLACK_M",
    "CLEARANCE_TOLERANCE_M",
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
]

# OccupancyGrid cell values (nav_msgs convention).
FREE = 0
OCCUPIED = 100
UNKNOWN = -1
# Cells at or above this value are occupied (map_server's default occupied_thresh 0.65, in percent).
OCCUPIED_MIN = 65
# A bound on map size, so that a mistyped resolution cannot exhaust memory (2048 x 2048 cells).
MAX_MAP_CELLS = 2048 * 2048
# Where the fast marching distance exceeds the straight line by less than this, D is the
# straight line (m): above the method's error (about 1 cm over 10 m at 5 cm cells), below any
# detour that matters.
GEODESIC_SLACK_M = 0.15
# Clearances within this of the robot's radius count as clear (m): positions on the lattice land
# exactly at the radius from grid-aligned walls, and rounding must not decide which side they are.
CLEARANCE_TOLERANCE_M = 1e-7
# The goal's source disc of the fast marching, in cells: between the lattice distances 1.118 and
# 1.414 of goals on round coordinates, so that no cell centre lies on its edge (where rounding
# would decide whether it is a source, and moving the map would move the field).
SOURCE_RADIUS_CELLS = 1.25
# The fast marching runs on cells of at least this side (m), a whole multiple of the map's (two for
# a 5 cm map): a 400 x 400 map's field then takes tens of milliseconds. D is interpolated from
# it; the map's own clearance still decides where the robot collides.
GEODESIC_CELL_M = 0.1
# Wall thickness of StaticMap.room (m), and the default rasterisation resolution (m).
ROOM_WALL_M = 0.3
DEFAULT_RESOLUTION_M = 0.05
# Outlines for polygon-based planners are simplified to this many cells.
POLYGON_TOLERANCE_CELLS = 0.3
# map_server's defaults for the optional YAML fields.
MAP_SERVER_DEFAULTS = {"negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.25, "mode": "trinary"}
MAP_SERVER_MODES = ("trinary", "scale", "raw")


class MapError(ValueError):
    """A map cannot be used; the one-line message says why."""


# --- obstacles ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Obstacle:
    """A shape in the world frame that blocks the robot (scenario YAML ``obstacles:``).

    :param kind: ``circle`` (``center``, ``radius_m``), ``rectangle`` (``center``, ``size`` =
        (width, height) before the rotation ``yaw_rad``), ``polygon`` (``points``, in order) or
        ``wall`` (a polyline ``points`` with a ``thickness_m``)
    """

    kind: str
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0
    size: tuple[float, float] = (0.0, 0.0)
    yaw_rad: float = 0.0
    points: tuple[tuple[float, float], ...] = ()
    thickness_m: float = 0.0

    KINDS = ("circle", "rectangle", "polygon", "wall")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise MapError(f"obstacle type {self.kind!r}: expected one of {', '.join(self.KINDS)}")
        numbers = [*self.center, self.radius_m, *self.size, self.yaw_rad, self.thickness_m,
                   *(v for p in self.points for v in p)]
        if not all(math.isfinite(v) for v in numbers):
            raise MapError(f"{self.kind}: every number must be finite")
        if self.kind == "circle" and not self.radius_m > 0:
            raise MapError(f"circle: radius must be > 0, got {self.radius_m}")
        if self.kind == "rectangle" and not (self.size[0] > 0 and self.size[1] > 0):
            raise MapError(f"rectangle: size must be > 0, got {list(self.size)}")
        if self.kind == "polygon" and len(self.points) < 3:
            raise MapError(f"polygon: needs at least 3 points, got {len(self.points)}")
        if self.kind == "wall" and (len(self.points) < 2 or not self.thickness_m > 0):
            raise MapError("wall: needs at least 2 points and a thickness > 0")

    def outline(self) -> np.ndarray:
        """The shape's vertices (m), shape (n, 2): a polygon (circles with 32 sides), for drawing."""
        if self.kind == "circle":
            a = np.linspace(0.0, 2.0 * math.pi, 33)[:-1]
            return np.asarray(self.center) + self.radius_m * np.stack([np.cos(a), np.sin(a)], axis=1)
        if self.kind == "rectangle":
            w, h = self.size[0] / 2.0, self.size[1] / 2.0
            corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
            c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
            return np.asarray(self.center) + corners @ np.array([[c, s], [-s, c]])
        return np.asarray(self.points, dtype=np.float64)

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) (m) of the shape."""
        pts = self.outline()
        pad = self.radius_m if self.kind == "circle" else (self.thickness_m / 2.0 if self.kind == "wall" else 0.0)
        return (float(pts[:, 0].min() - pad), float(pts[:, 1].min() - pad),
                float(pts[:, 0].max() + pad), float(pts[:, 1].max() + pad))

    def covers(self, xy: np.ndarray) -> np.ndarray:
        """Which points (m), shape (..., 2), lie inside the shape (boolean, shape (...))."""
        if self.kind == "circle":
            return np.hypot(xy[..., 0] - self.center[0], xy[..., 1] - self.center[1]) <= self.radius_m
        if self.kind == "wall":
            pts = np.asarray(self.points, dtype=np.float64)
            inside = np.zeros(xy.shape[:-1], dtype=bool)
            for a, b in zip(pts[:-1], pts[1:], strict=True):
                inside |= _segment_distance(xy, a, b) <= self.thickness_m / 2.0
            return inside
        return _inside_polygon(xy, self.outline())

    def to_dict(self) -> dict[str, Any]:
        """The scenario YAML form."""
        if self.kind == "circle":
            return {"type": "circle", "center": list(self.center), "radius": self.radius_m}
        if self.kind == "rectangle":
            return {"type": "rectangle", "center": list(self.center), "size": list(self.size), "yaw": self.yaw_rad}
        out: dict[str, Any] = {"type": self.kind, "points": [list(p) for p in self.points]}
        if self.kind == "wall":
            out["thickness"] = self.thickness_m
        return out

    def transformed(self, dx_m: float, dy_m: float, quarter_turns: int = 0) -> Obstacle:
        """The shape rotated by ``quarter_turns`` x 90 degrees about the origin, then moved."""
        def move(p: Sequence[float]) -> tuple[float, float]:
            x, y = _quarter_turn(float(p[0]), float(p[1]), quarter_turns)
            return (x + dx_m, y + dy_m)

        from dataclasses import replace

        return replace(self, center=move(self.center), points=tuple(move(p) for p in self.points),
                       yaw_rad=self.yaw_rad + quarter_turns * math.pi / 2.0)


def obstacle_from_dict(data: Any, where: str = "obstacle") -> Obstacle:
    """Parse one ``obstacles:`` entry of a scenario file.

    :raises MapError: naming the field
    """
    if not isinstance(data, dict) or "type" not in data:
        raise MapError(f"{where}: expected a mapping with a 'type' ({', '.join(Obstacle.KINDS)}), got {data!r}")
    kind = data["type"]
    allowed = {"circle": {"type", "center", "radius"}, "rectangle": {"type", "center", "size", "yaw"},
               "polygon": {"type", "points"}, "wall": {"type", "points", "thickness"}}
    if kind not in allowed:
        raise MapError(f"{where}: type {kind!r}: expected one of {', '.join(Obstacle.KINDS)}")
    extra = sorted(set(data) - allowed[kind])
    if extra:
        raise MapError(f"{where}: {kind} has no field {extra[0]!r}; expected {', '.join(sorted(allowed[kind]))}")

    def number(key: str, default: Any = None) -> float:
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MapError(f"{where}: field {key!r}: expected a number, got {value!r}")
        return float(value)

    def pair(key: str) -> tuple[float, float]:
        value = data.get(key)
        if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise MapError(f"{where}: field {key!r}: expected [x, y], got {value!r}")
        return (float(value[0]), float(value[1]))

    def points() -> tuple[tuple[float, float], ...]:
        value = data.get("points")
        if not isinstance(value, (list, tuple)):
            raise MapError(f"{where}: field 'points': expected a list of [x, y], got {value!r}")
        out = []
        for i, p in enumerate(value):
            if not isinstance(p, (list, tuple)) or len(p) != 2 or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in p):
                raise MapError(f"{where}: field 'points[{i}]': expected [x, y], got {p!r}")
            out.append((float(p[0]), float(p[1])))
        return tuple(out)

    try:
        if kind == "circle":
            return Obstacle("circle", center=pair("center"), radius_m=number("radius"))
        if kind == "rectangle":
            return Obstacle("rectangle", center=pair("center"), size=pair("size"), yaw_rad=number("yaw", 0.0))
        if kind == "polygon":
            return Obstacle("polygon", points=points())
        return Obstacle("wall", points=points(), thickness_m=number("thickness"))
    except MapError as exc:
        raise MapError(f"{where}: {exc}") from None


def _segment_distance(xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = float(ab @ ab)
    t = np.clip(((xy - a) @ ab) / denom, 0.0, 1.0) if denom > 0 else np.zeros(xy.shape[:-1])
    closest = a + t[..., None] * ab
    return np.linalg.norm(xy - closest, axis=-1)


def _inside_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised over points (the polygon has a handful of vertices)."""
    x, y = xy[..., 0], xy[..., 1]
    inside = np.zeros(xy.shape[:-1], dtype=bool)
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        crosses = (yi > y) != (yj > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = (xj - xi) * (y - yi) / (yj - yi) + xi
        inside ^= crosses & (x < x_at)
        j = i
    return inside


def _quarter_turn(x: float, y: float, quarter_turns: int) -> tuple[float, float]:
    for _ in range(int(quarter_turns) % 4):
        x, y = -y, x
    return x, y


# --- the map --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class StaticMap:
    """An occupancy grid in the world frame (module docstring).

    :param data: int8 cell values, shape (height, width): 0..100, -1 unknown; row 0 at the origin
    :param resolution_m: cell side (m)
    :param origin_xy_m: world position of the corner of cell (0, 0) (m)
    :param origin_yaw_rad: rotation of the grid's axes in the world frame (rad)
    :param frame_id: the frame of the origin
    :param occupied_min: cells with a value at or above this are occupied
    :param source: where the map came from, for messages
    :param convex_free: every free cell sees every other in a straight line (a walled room without
        inner obstacles): the distance to any goal is then the straight line, no fast marching
    """

    data: np.ndarray
    resolution_m: float
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
    origin_yaw_rad: float = 0.0
    frame_id: str = "map"
    occupied_min: int = OCCUPIED_MIN
    source: str = ""
    convex_free: bool = False
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        what = self.source or "map"
        if data.ndim != 2 or data.size == 0:
            raise MapError(f"{what}: the grid must be 2-D and non-empty, got shape {data.shape}")
        if data.size > MAX_MAP_CELLS:
            raise MapError(f"{what}: {data.shape[1]}x{data.shape[0]} cells exceed the limit of {MAX_MAP_CELLS} "
                           "cells; use a coarser resolution or a smaller map")
        if not (isinstance(self.resolution_m, (int, float)) and math.isfinite(self.resolution_m)
                and self.resolution_m > 0):
            raise MapError(f"{what}: resolution must be a finite number > 0, got {self.resolution_m!r}")
        if not all(math.isfinite(float(v)) for v in (*self.origin_xy_m, self.origin_yaw_rad)):
            raise MapError(f"{what}: the origin must be finite, got {list(self.origin_xy_m)} yaw {self.origin_yaw_rad}")
        frozen = np.array(data, dtype=np.int8, copy=True)
        frozen.setflags(write=False)
        object.__setattr__(self, "data", frozen)
        object.__setattr__(self, "resolution_m", float(self.resolution_m))
        object.__setattr__(self, "origin_xy_m", (float(self.origin_xy_m[0]), float(self.origin_xy_m[1])))
        object.__setattr__(self, "origin_yaw_rad", float(self.origin_yaw_rad))

    # --- construction ---------------------------------------------------------------------------

    @classmethod
    def from_occupancy_grid(cls, width: int, height: int, resolution_m: float, origin_x_m: float, origin_y_m: float,
                            origin_yaw_rad: float, data: Any, frame_id: str = "map",
                            source: str = "OccupancyGrid") -> StaticMap:
        """A map from the fields of a ``nav_msgs/OccupancyGrid`` (row-major ``data``, row 0 at the origin).

        :raises MapError: when ``data`` does not hold width x height values, or any field is bad
        """
        if int(width) < 1 or int(height) < 1:
            raise MapError(f"{source}: the map is {width}x{height} cells; it needs at least one")
        if int(width) * int(height) > MAX_MAP_CELLS:
            raise MapError(f"{source}: {width}x{height} cells exceed the limit of {MAX_MAP_CELLS} cells")
        values = np.asarray(data, dtype=np.int16).reshape(-1)
        if values.size != int(width) * int(height):
            raise MapError(f"{source}: data holds {values.size} values, but width x height is "
                           f"{width} x {height} = {int(width) * int(height)}")
        if values.size and (values.min() < -1 or values.max() > 100):
            raise MapError(f"{source}: cell values must lie in -1..100, got {int(values.min())}..{int(values.max())}")
        return cls(values.reshape(int(height), int(width)).astype(np.int8), float(resolution_m),
                   (float(origin_x_m), float(origin_y_m)), float(origin_yaw_rad), frame_id=frame_id, source=source)

    @classmethod
    def from_yaml(cls, path: str | Path, frame_id: str = "map") -> StaticMap:
        """A Nav2 map_server map: its YAML and the PGM/PNG image it names, read as map_server reads them.

        The YAML holds ``image`` (relative to the YAML's folder), ``resolution``, ``origin``
        [x, y, yaw], and optionally ``negate``, ``occupied_thresh``, ``free_thresh`` and ``mode``
        (``trinary``, the default; ``scale``; ``raw``). Each pixel's shade is the mean of its
        colour channels over 0..1 (in ``trinary`` mode an alpha channel is averaged in as
        1 - alpha); its occupancy is ``1 - shade`` (``shade`` with ``negate``). ``trinary``: above
        ``occupied_thresh`` occupied (100), below ``free_thresh`` free (0), else unknown (-1);
        ``scale``: the same, but in between ``round(100 (occ - free) / (occupied - free))``, and a
        pixel that is not opaque is unknown; ``raw``: the grey value itself. The image's top row is
        the map's last row.

        :raises MapError: naming the file and the field
        """
        import yaml

        path = Path(path)
        where = str(path)
        try:
            meta = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise MapError(f"{where}: cannot read the map YAML: {exc.strerror or exc}") from None
        except yaml.YAMLError as exc:
            raise MapError(f"{where}: not valid YAML: {exc}") from None
        if not isinstance(meta, dict):
            raise MapError(f"{where}: expected a map_server YAML mapping")
        for key in ("image", "resolution", "origin"):
            if key not in meta:
                raise MapError(f"{where}: field {key!r}: missing")
        params = {**MAP_SERVER_DEFAULTS, **{k: meta[k] for k in MAP_SERVER_DEFAULTS if k in meta}}
        mode = str(params["mode"]).lower()
        if mode not in MAP_SERVER_MODES:
            raise MapError(
                f"{where}: field 'mode': expected one of {', '.join(MAP_SERVER_MODES)}, got {params['mode']!r}")
        origin = meta["origin"]
        if not isinstance(origin, (list, tuple)) or len(origin) != 3:
            raise MapError(f"{where}: field 'origin': expected [x, y, yaw], got {origin!r}")
        try:
            resolution = float(meta["resolution"])
            ox, oy, oyaw = (float(v) for v in origin)
            occ_t, free_t = float(params["occupied_thresh"]), float(params["free_thresh"])
            negate = bool(int(params["negate"]))
        except (TypeError, ValueError) as exc:
            raise MapError(f"{where}: a number is not a number: {exc}") from None
        image = path.parent / str(meta["image"])
        try:
            from PIL import Image

            with Image.open(image) as img:
                img.load()
                bands = img.getbands()
                pixels = np.asarray(img.convert("RGBA" if "A" in bands else ("RGB" if len(bands) >= 3 else "L")))
        except FileNotFoundError:
            raise MapError(f"{where}: field 'image': {str(image)!r} does not exist") from None
        except OSError as exc:
            raise MapError(f"{where}: field 'image': {str(image)!r} is not a readable image ({exc})") from None
        pixels = pixels.astype(np.float64)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        has_alpha = pixels.shape[-1] == 4
        colours = pixels[..., :3] if pixels.shape[-1] >= 3 else pixels[..., :1]
        alpha = pixels[..., 3] if has_alpha else np.full(pixels.shape[:2], 255.0)
        if mode == "raw":
            cells = np.clip(np.rint(colours.mean(axis=-1)), -128, 127)
        else:
            channels = [colours[..., i] for i in range(colours.shape[-1])]
            if mode == "trinary" and has_alpha:
                channels.append(255.0 - alpha)
            shade = np.mean(channels, axis=0) / 255.0
            occ = shade if negate else 1.0 - shade
            cells = np.full(occ.shape, UNKNOWN, dtype=np.float64)
            cells[occ < free_t] = FREE
            cells[occ > occ_t] = OCCUPIED
            if mode == "scale":
                between = (occ >= free_t) & (occ <= occ_t)
                cells[between] = np.rint((occ[between] - free_t) / (occ_t - free_t) * 100.0)
                cells[alpha < 255.0] = UNKNOWN
        grid = cells[::-1].astype(np.int8)  # the image's top row is the map's last row
        if grid.size > MAX_MAP_CELLS:
            raise MapError(f"{where}: {grid.shape[1]}x{grid.shape[0]} cells exceed the limit of {MAX_MAP_CELLS} cells")
        return cls(grid, resolution, (ox, oy), oyaw, frame_id=frame_id, source=where)

    @classmethod
    def from_obstacles(cls, obstacles: Sequence[Obstacle], resolution_m: float = DEFAULT_RESOLUTION_M,
                       bounds: tuple[float, float, float, float] | None = None, base: StaticMap | None = None,
                       frame_id: str = "map", source: str = "obstacles") -> StaticMap:
        """Shapes rasterised at ``resolution_m``: a cell is occupied when its centre lies inside one.

        :param obstacles: the shapes
        :param resolution_m: cell side (m) of a new grid
        :param bounds: (xmin, ymin, xmax, ymax) (m) of a new grid; default: the shapes' bounds
            plus a margin of 2 m (the rest is free)
        :param base: draw the shapes onto this map instead (its grid, resolution and frame)
        """
        if base is not None:
            grid = np.array(base.data, dtype=np.int8)
            centres = base.cell_centres()
            for ob in obstacles:
                grid[ob.covers(centres)] = OCCUPIED
            return cls(grid, base.resolution_m, base.origin_xy_m, base.origin_yaw_rad, base.frame_id,
                       base.occupied_min, source=f"{base.source} + {source}")
        if not obstacles and bounds is None:
            raise MapError(f"{source}: no obstacles and no bounds: nothing to rasterise")
        if bounds is None:
            boxes = np.array([ob.bounds() for ob in obstacles])
            margin = 2.0
            bounds = (boxes[:, 0].min() - margin, boxes[:, 1].min() - margin, boxes[:, 2].max() + margin,
                      boxes[:, 3].max() + margin)
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        width = max(1, int(math.ceil((xmax - xmin) / resolution_m - 1e-9)))
        height = max(1, int(math.ceil((ymax - ymin) / resolution_m - 1e-9)))
        if width * height > MAX_MAP_CELLS:
            raise MapError(f"{source}: {width}x{height} cells exceed the limit of {MAX_MAP_CELLS} cells")
        empty = cls(np.zeros((height, width), dtype=np.int8), resolution_m, (xmin, ymin), 0.0, frame_id, source=source)
        return cls.from_obstacles(obstacles, base=empty, source=source) if obstacles else empty

    @classmethod
    def room(cls, width_m: float, height_m: float, resolution_m: float = DEFAULT_RESOLUTION_M,
             wall_m: float = ROOM_WALL_M, frame_id: str = "map") -> StaticMap:
        """The walls of a rectangular room ``[0, width_m] x [0, height_m]``: free inside, walls of
        ``wall_m`` around it, the map's cell edges on the room's edges."""
        if not (width_m > 0 and height_m > 0):
            raise MapError(f"room: width and height must be > 0, got {width_m} x {height_m}")
        pad = max(1, int(math.ceil(wall_m / resolution_m - 1e-9)))
        inner_w = int(round(width_m / resolution_m))
        inner_h = int(round(height_m / resolution_m))
        if abs(inner_w * resolution_m - width_m) > 1e-9 or abs(inner_h * resolution_m - height_m) > 1e-9:
            raise MapError(f"room: {width_m} x {height_m} m is not a whole number of {resolution_m} m cells")
        grid = np.full((inner_h + 2 * pad, inner_w + 2 * pad), OCCUPIED, dtype=np.int8)
        grid[pad:-pad, pad:-pad] = FREE
        origin = (-pad * resolution_m, -pad * resolution_m)
        return cls(grid, resolution_m, origin, 0.0, frame_id, source=f"room {width_m:g} x {height_m:g} m",
                   convex_free=True)

    # --- geometry -------------------------------------------------------------------------------

    @property
    def height_cells(self) -> int:
        """Rows (along the map's +y)."""
        return int(self.data.shape[0])

    @property
    def width_cells(self) -> int:
        """Columns (along the map's +x)."""
        return int(self.data.shape[1])

    @cached_property
    def _rotation(self) -> tuple[float, float]:
        return math.cos(self.origin_yaw_rad), math.sin(self.origin_yaw_rad)

    def to_local(self, xy_m: Any) -> np.ndarray:
        """World points (m), shape (..., 2), in the map's own axes from its origin (m)."""
        c, s = self._rotation
        d = np.asarray(xy_m, dtype=np.float64) - self.origin_xy_m
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)

    def to_world(self, local_m: Any) -> np.ndarray:
        """Inverse of :meth:`to_local`."""
        c, s = self._rotation
        u = np.asarray(local_m, dtype=np.float64)
        return np.stack([c * u[..., 0] - s * u[..., 1], s * u[..., 0] + c * u[..., 1]], axis=-1) + self.origin_xy_m

    def cell_centres(self) -> np.ndarray:
        """World positions (m) of every cell centre, shape (height, width, 2)."""
        jj, ii = np.mgrid[0:self.height_cells, 0:self.width_cells]
        local = np.stack([(ii + 0.5) * self.resolution_m, (jj + 0.5) * self.resolution_m], axis=-1)
        return self.to_world(local)

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) (m) of the grid's corners in the world frame."""
        w, h = self.width_cells * self.resolution_m, self.height_cells * self.resolution_m
        corners = self.to_world(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))
        return (float(corners[:, 0].min()), float(corners[:, 1].min()), float(corners[:, 0].max()),
                float(corners[:, 1].max()))

    @property
    def blocked(self) -> np.ndarray:
        """Cells the robot may not touch: unknown, or at or above ``occupied_min``; shape (height, width)."""
        if "blocked" not in self._cache:
            self._cache["blocked"] = (self.data < 0) | (self.data >= self.occupied_min)
        return self._cache["blocked"]

    # --- clearance ------------------------------------------------------------------------------

    @property
    def clearance_grid(self) -> np.ndarray:
        """The signed distance (m) from each cell centre to the nearest blocked cell's square
        (negative: how deep inside), on the grid padded by one blocked cell on every side (the
        outside of the map is blocked); shape (height + 2, width + 2)."""
        self._clearance_tables()
        return self._cache["sdf"]

    def _clearance_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(signed distance grid, row and column of each padded cell's nearest blocked cell)."""
        if "sdf" not in self._cache:
            padded = np.pad(self.blocked, 1, constant_values=True)
            sdf, nearest = _signed_clearance(padded, self.resolution_m)
            self._cache["sdf"], self._cache["nearest"] = sdf, nearest
        return self._cache["sdf"], *self._cache["nearest"]

    def _padded_index(self, xy_m: Any) -> np.ndarray:
        """Continuous index (column, row) of points in the padded grid's cell-centre lattice."""
        return self.to_local(xy_m) / self.resolution_m + 0.5  # +1 for the pad, -0.5 to centres

    def clearance_m(self, xy_m: Any) -> np.ndarray:
        """The distance (m) from each point, shape (..., 2), to the nearest blocked cell; negative
        inside one, and outside the map at most minus the distance to its edge.

        In free space it is exact: the nearest blocked square of one of the four surrounding cell
        centres is the point's own nearest, so the distance to each of those squares is computed
        and the least taken (:func:`clearance_at`, compiled).
        """
        xy = np.asarray(xy_m, dtype=np.float64)
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        out = np.empty(len(flat))
        _clearances(flat, out, *self.kernel_tables())
        return out.reshape(xy.shape[:-1])

    def kernel_tables(self) -> tuple[Any, ...]:
        """What the compiled queries take: (signed distance grid, nearest blocked row and column,
        padded blocked mask, origin x, origin y, cos yaw, sin yaw, resolution)."""
        if "tables" not in self._cache:
            sdf, near_j, near_i = self._clearance_tables()
            c, s = self._rotation
            self._cache["tables"] = (sdf, near_j.astype(np.int32), near_i.astype(np.int32),
                                     np.ascontiguousarray(self._padded_blocked), self.origin_xy_m[0],
                                     self.origin_xy_m[1], c, s, self.resolution_m)
        return self._cache["tables"]

    @cached_property
    def _padded_blocked(self) -> np.ndarray:
        return np.pad(self.blocked, 1, constant_values=True)

    def segments_free(self, a_xy: Any, b_xy: Any, radius_m: float) -> np.ndarray:
        """Whether a disc of ``radius_m`` moving straight from ``a`` to ``b`` keeps off every
        blocked cell (clearance >= radius at samples every half cell, both ends included).

        :param a_xy: segment starts (m), shape (..., 2)
        :param b_xy: segment ends (m), same shape
        :return: boolean, shape (...)
        """
        a = np.asarray(a_xy, dtype=np.float64)
        b = np.asarray(b_xy, dtype=np.float64)
        a, b = np.broadcast_arrays(a, b)
        length = float(np.max(np.linalg.norm(b - a, axis=-1))) if a.size else 0.0
        n = max(2, int(math.ceil(length / (0.5 * self.resolution_m))) + 1)
        t = np.linspace(0.0, 1.0, n)
        samples = a[..., None, :] + t[:, None] * (b - a)[..., None, :]
        return np.all(self.clearance_m(samples) >= radius_m - CLEARANCE_TOLERANCE_M, axis=-1)

    def ray_free_m(self, origin_xy: Any, yaws_rad: Any, radius_m: float, max_range_m: float) -> np.ndarray:
        """How far (m) a disc of ``radius_m`` can move from ``origin_xy`` along each yaw before it
        touches a blocked cell, up to ``max_range_m`` (a coarse laser scan of the inflated map),
        in steps of half a cell.

        :param origin_xy: the start (m), shape (2,)
        :param yaws_rad: directions (rad), shape (n,)
        :return: shape (n,), in [0, max_range_m]; 0 when the start itself is not free
        """
        yaws = np.ascontiguousarray(np.asarray(yaws_rad, dtype=np.float64).reshape(-1))
        out = np.empty(len(yaws))
        origin = np.asarray(origin_xy, dtype=np.float64).reshape(2)
        _rays(float(origin[0]), float(origin[1]), yaws, float(radius_m), float(max_range_m), out, *self.kernel_tables())
        return out

    # --- conversions ----------------------------------------------------------------------------

    def obstacle_polygons(self) -> list[np.ndarray]:
        """The outlines (m, world frame) of the blocked regions, for planners that take polygons (RVO2,
        the social force model): contours of the blocked mask, simplified to half a cell, each with
        the blocked side on its left. The map's outside is blocked, so free space is enclosed by
        the outer outline (clockwise). Computed once per map; the arrays are read-only."""
        if "polygons" in self._cache:
            return list(self._cache["polygons"])
        from skimage import measure

        padded = np.pad(self.blocked.astype(np.float64), 1, constant_values=1.0)
        out = []
        # positive_orientation="low": each contour winds counter-clockwise around free cells in
        # (row, column) order, which is clockwise in (x, y): the blocked side is on the left.
        for contour in measure.find_contours(padded, 0.5, positive_orientation="low"):
            simple = measure.approximate_polygon(contour, tolerance=POLYGON_TOLERANCE_CELLS)
            if len(simple) < 4:
                continue
            rows, cols = simple[:-1, 0], simple[:-1, 1]
            local = np.stack([(cols - 0.5) * self.resolution_m, (rows - 0.5) * self.resolution_m], axis=-1)
            polygon = self.to_world(local)
            polygon.setflags(write=False)
            out.append(polygon)
        self._cache["polygons"] = tuple(out)
        return out

    def transformed(self, dx_m: float, dy_m: float, quarter_turns: int = 0) -> StaticMap:
        """The same map rotated by ``quarter_turns`` x 90 degrees about the world origin, then moved
        by (dx, dy): cell for cell, so that a scene and its moved copy see the same walls."""
        ox, oy = _quarter_turn(*self.origin_xy_m, quarter_turns)
        return StaticMap(self.data, self.resolution_m, (ox + dx_m, oy + dy_m),
                         self.origin_yaw_rad + quarter_turns * math.pi / 2.0, self.frame_id, self.occupied_min,
                         self.source, self.convex_free)

    def geodesic(self, goal_xy: Any, robot_radius_m: float) -> GeodesicField:
        """The distance field to ``goal_xy`` for a robot of ``robot_radius_m`` (cached per goal)."""
        key = (round(float(goal_xy[0]), 9), round(float(goal_xy[1]), 9), float(robot_radius_m))
        fields = self._cache.setdefault("geodesic", {})
        if key not in fields:
            if len(fields) >= 8:
                fields.pop(next(iter(fields)))
            fields[key] = GeodesicField(self, goal_xy, robot_radius_m)
        return fields[key]


def _signed_clearance(blocked: np.ndarray, res: float) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Signed distance (m) from every cell centre to the nearest cell of the other kind's square,
    and the (row, column) of every cell's nearest blocked cell (a blocked cell's is itself)."""
    out = np.zeros(blocked.shape, dtype=np.float64)
    jj, ii = np.indices(blocked.shape)
    nearest = (jj.copy(), ii.copy())
    for mask, sign in ((~blocked, 1.0), (blocked, -1.0)):
        if mask.all():
            # no cell of the other kind: a finite bound (the grid's diagonal) keeps queries free of NaN
            out[mask] = sign * float(np.hypot(*blocked.shape)) * res
            continue
        if not mask.any():
            continue
        # distance from each cell of `mask` to the nearest cell outside it (centre to centre),
        # then to that cell's square: subtract half a cell along each axis
        _, (nj, ni) = ndimage.distance_transform_edt(mask, return_indices=True)
        dx = np.maximum(np.abs(ii - ni) - 0.5, 0.0) * res
        dy = np.maximum(np.abs(jj - nj) - 0.5, 0.0) * res
        out[mask] = sign * np.hypot(dx, dy)[mask]
        if sign > 0:
            nearest = (nj, ni)
    return out, nearest


# --- compiled queries -----------------------------------------------------------------------------

@njit(cache=True, inline="always")
def clearance_at(x: float, y: float, sdf: np.ndarray, near_j: np.ndarray, near_i: np.ndarray,
                 blocked: np.ndarray, ox: float, oy: float, c: float, s: float, res: float) -> float:
    """:meth:`StaticMap.clearance_m` of one point (m), from :meth:`StaticMap.kernel_tables`."""
    dx0 = x - ox
    dy0 = y - oy
    u = (c * dx0 + s * dy0) / res + 0.5
    v = (-s * dx0 + c * dy0) / res + 0.5
    h, w = sdf.shape
    uc = min(max(u, 0.0), w - 1.0)
    vc = min(max(v, 0.0), h - 1.0)
    i0 = min(int(math.floor(uc)), w - 2)
    j0 = min(int(math.floor(vc)), h - 2)
    ku = min(max(int(math.floor(u + 0.5)), 0), w - 1)
    kv = min(max(int(math.floor(v + 0.5)), 0), h - 1)
    if u < 0.0 or v < 0.0 or u > w - 1.0 or v > h - 1.0 or blocked[kv, ku]:
        fx = uc - i0
        fy = vc - j0
        inside = ((1 - fx) * (1 - fy) * sdf[j0, i0] + fx * (1 - fy) * sdf[j0, i0 + 1]
                  + (1 - fx) * fy * sdf[j0 + 1, i0] + fx * fy * sdf[j0 + 1, i0 + 1])
        inside -= math.hypot(u - uc, v - vc) * res
        return min(inside, 0.0)
    best = np.inf
    for dj in range(2):
        for di in range(2):
            cj = near_j[j0 + dj, i0 + di]
            ci = near_i[j0 + dj, i0 + di]
            ex = max(abs(u - ci) - 0.5, 0.0)
            ey = max(abs(v - cj) - 0.5, 0.0)
            d = math.sqrt(ex * ex + ey * ey) * res
            if d < best:
                best = d
    return best


@njit(cache=True)
def _clearances(xy: np.ndarray, out: np.ndarray, sdf: np.ndarray, near_j: np.ndarray, near_i: np.ndarray,
                blocked: np.ndarray, ox: float, oy: float, c: float, s: float, res: float) -> None:
    for k in range(xy.shape[0]):
        out[k] = clearance_at(xy[k, 0], xy[k, 1], sdf, near_j, near_i, blocked, ox, oy, c, s, res)


@njit(cache=True)
def segment_free(ax: float, ay: float, bx: float, by: float, radius: float, sdf: np.ndarray, near_j: np.ndarray,
                 near_i: np.ndarray, blocked: np.ndarray, ox: float, oy: float, c: float, s: float,
                 res: float) -> bool:
    """Whether a disc of ``radius`` (m) moving from a to b keeps off the blocked cells: clearance
    at least the radius at samples every half cell, both ends included. Clearance is 1-Lipschitz,
    so where the start's clearance exceeds the radius by the segment's length no sample is needed."""
    radius = radius - CLEARANCE_TOLERANCE_M
    length = math.hypot(bx - ax, by - ay)
    start = clearance_at(ax, ay, sdf, near_j, near_i, blocked, ox, oy, c, s, res)
    if start >= radius + length:
        return True
    if start < radius:
        return False
    n = max(1, int(math.ceil(length / (0.5 * res))))
    for k in range(1, n + 1):
        t = k / n
        if clearance_at(ax + t * (bx - ax), ay + t * (by - ay), sdf, near_j, near_i, blocked, ox, oy, c, s,
                        res) < radius:
            return False
    return True


@njit(cache=True)
def _rays(x: float, y: float, yaws: np.ndarray, radius: float, max_range: float, out: np.ndarray, sdf: np.ndarray,
          near_j: np.ndarray, near_i: np.ndarray, blocked: np.ndarray, ox: float, oy: float, c: float, s: float,
          res: float) -> None:
    step = 0.5 * res
    n = int(math.ceil(max_range / step))
    radius = radius - CLEARANCE_TOLERANCE_M
    here = clearance_at(x, y, sdf, near_j, near_i, blocked, ox, oy, c, s, res)
    for r in range(yaws.shape[0]):
        if here < radius:
            out[r] = 0.0
            continue
        hx = math.cos(yaws[r])
        hy = math.sin(yaws[r])
        free = max_range
        k = 1
        while k <= n:
            dist = min(k * step, max_range)
            clear = clearance_at(x + dist * hx, y + dist * hy, sdf, near_j, near_i, blocked, ox, oy, c, s, res)
            if clear < radius:
                free = (k - 1) * step
                break
            # clearance is 1-Lipschitz: nothing is hit before clear - radius further on
            k = max(k + 1, int(math.floor((dist + clear - radius) / step)))
        out[r] = min(free, max_range)


# --- the geodesic distance ------------------------------------------------------------------------

class GeodesicField:
    """D, the distance (m) from any point to the goal around the walls (module docstring).

    :param static_map: the map; None is free space (D is the straight line)
    :param goal_xy: the goal (m)
    :param robot_radius_m: the robot's disc; cells where it does not fit are not crossed
    :raises MapError: when the goal is inside a wall or closer to one than the robot's radius
    """

    def __init__(self, static_map: StaticMap | None, goal_xy: Any, robot_radius_m: float) -> None:
        self.map = static_map
        self.goal_xy = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(self.goal_xy)):
            raise MapError(f"the goal must be finite, got {self.goal_xy.tolist()}")
        self.robot_radius_m = float(robot_radius_m)
        # D_fmm at the centres of the marching cells (inf: unreachable): ``factor`` x ``factor``
        # blocks of the padded map grid; a point's continuous index into it is
        # local / grid_resolution_m + grid_offset
        self.grid: np.ndarray | None = None
        self.factor = 1
        self.grid_resolution_m = 1.0
        self.grid_offset = 0.5
        if static_map is None:
            return
        clearance = float(static_map.clearance_m(self.goal_xy))
        if clearance < self.robot_radius_m - CLEARANCE_TOLERANCE_M:
            where = "inside a wall or outside the map" if clearance < 0 else (
                f"{clearance:.2f} m from a wall, closer than the robot's radius {self.robot_radius_m:g} m")
            raise MapError(f"goal ({self.goal_xy[0]:.2f}, {self.goal_xy[1]:.2f}) is {where}")
        if static_map.convex_free:
            return  # every free point sees the goal: the straight line
        self.factor = max(1, int(math.floor(GEODESIC_CELL_M / static_map.resolution_m + 1e-9)))
        self.grid_resolution_m = self.factor * static_map.resolution_m
        # fine padded index u = local / res + 0.5; block I's centre is at u = I f + (f - 1) / 2
        self.grid_offset = (2.0 - self.factor) / (2.0 * self.factor)
        self.grid = _fast_marching(static_map, self.goal_xy, self.robot_radius_m, self.factor)

    def index_affine(self) -> tuple[float, float, float, float, float, float]:
        """(origin x, origin y, cos yaw, sin yaw, grid resolution, offset) of :attr:`grid`, for
        compiled queries: a world point's continuous (column, row) index is
        ``R(-yaw) (p - origin) / resolution + offset``."""
        assert self.map is not None
        c, s = self.map._rotation
        return (self.map.origin_xy_m[0], self.map.origin_xy_m[1], c, s, self.grid_resolution_m, self.grid_offset)

    @cached_property
    def _affine(self) -> tuple[float, float, float, float, float, float, float, float]:
        """(goal x, goal y) and :meth:`index_affine`, the compiled queries' arguments."""
        return (float(self.goal_xy[0]), float(self.goal_xy[1]), *(float(v) for v in self.index_affine()))

    def distance_m(self, xy_m: Any) -> np.ndarray:
        """D (m) at points, shape (..., 2); inf where no path reaches the goal."""
        xy = np.asarray(xy_m, dtype=np.float64)
        if self.grid is None:
            return np.hypot(xy[..., 0] - self.goal_xy[0], xy[..., 1] - self.goal_xy[1])
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        out = np.empty(len(flat))
        _geodesic_distances(flat, out, self.grid, *self._affine)
        return out.reshape(xy.shape[:-1])

    def reachable(self, xy_m: Any) -> np.ndarray:
        """Whether a path reaches the goal from each point."""
        return np.isfinite(self.distance_m(xy_m))

    def descent_direction(self, xy_m: Any) -> np.ndarray:
        """Unit vectors along which D falls fastest at each point, shape (..., 2) (toward the goal
        where it is in the straight line's regime; zero at the goal)."""
        xy = np.asarray(xy_m, dtype=np.float64)
        if self.grid is None:
            to_goal = self.goal_xy - xy
            norm = np.linalg.norm(to_goal, axis=-1, keepdims=True)
            return np.divide(to_goal, norm, out=np.zeros_like(to_goal), where=norm > 0)
        assert self.map is not None
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        out = np.empty_like(flat)
        _geodesic_descents(flat, out, 0.5 * self.map.resolution_m, self.grid, *self._affine)
        return out.reshape(xy.shape)


@njit(cache=True, inline="always")
def _geodesic_at(x: float, y: float, grid: np.ndarray, gx: float, gy: float, ox: float, oy: float, c: float,
                 s: float, res: float, offset: float) -> float:
    """:meth:`GeodesicField.distance_m` of one point (m): the marched D interpolated bilinearly
    (inf off the grid or next to unreachable blocks), at least the straight line."""
    straight = np.hypot(x - gx, y - gy)
    dx0 = x - ox
    dy0 = y - oy
    u = (c * dx0 + s * dy0) / res + offset
    v = (-s * dx0 + c * dy0) / res + offset
    h, w = grid.shape
    if not (0.0 <= u <= w - 1.0 and 0.0 <= v <= h - 1.0):  # off the grid, or not a number
        return np.inf
    i0 = min(int(math.floor(u)), w - 2)
    j0 = min(int(math.floor(v)), h - 2)
    fx = u - i0
    fy = v - j0
    marched = ((1 - fx) * (1 - fy) * grid[j0, i0] + fx * (1 - fy) * grid[j0, i0 + 1]
               + (1 - fx) * fy * grid[j0 + 1, i0] + fx * fy * grid[j0 + 1, i0 + 1])
    if not math.isfinite(marched):
        return np.inf
    return max(straight, marched - GEODESIC_SLACK_M)


@njit(cache=True)
def _geodesic_distances(xy: np.ndarray, out: np.ndarray, grid: np.ndarray, gx: float, gy: float, ox: float,
                        oy: float, c: float, s: float, res: float, offset: float) -> None:
    for k in range(xy.shape[0]):
        out[k] = _geodesic_at(xy[k, 0], xy[k, 1], grid, gx, gy, ox, oy, c, s, res, offset)


@njit(cache=True)
def _geodesic_descents(xy: np.ndarray, out: np.ndarray, h: float, grid: np.ndarray, gx: float, gy: float,
                       ox: float, oy: float, c: float, s: float, res: float, offset: float) -> None:
    """Central differences of D over +-h (m) per point, normalised and negated; the unit vector
    to the goal where a difference is not finite or vanishes (zero at the goal)."""
    for k in range(xy.shape[0]):
        x, y = xy[k, 0], xy[k, 1]
        dx = (_geodesic_at(x + h, y, grid, gx, gy, ox, oy, c, s, res, offset)
              - _geodesic_at(x - h, y, grid, gx, gy, ox, oy, c, s, res, offset))
        dy = (_geodesic_at(x, y + h, grid, gx, gy, ox, oy, c, s, res, offset)
              - _geodesic_at(x, y - h, grid, gx, gy, ox, oy, c, s, res, offset))
        gnorm = math.sqrt(dx * dx + dy * dy)
        if math.isfinite(dx) and math.isfinite(dy) and gnorm > 0:
            out[k, 0] = -dx / gnorm
            out[k, 1] = -dy / gnorm
            continue
        tx = gx - x
        ty = gy - y
        norm = math.sqrt(tx * tx + ty * ty)
        out[k, 0] = tx / norm if norm > 0 else 0.0
        out[k, 1] = ty / norm if norm > 0 else 0.0


def _fast_marching(static_map: StaticMap, goal_xy: np.ndarray, radius_m: float, factor: int = 1) -> np.ndarray:
    """D_fmm at the centres of ``factor`` x ``factor`` blocks of the padded grid: second-order fast
    marching from a small disc around the goal through the blocks whose centre the robot's disc
    fits at, then filled a few blocks into the others (so that a robot exactly at its radius from
    a wall interpolates finite values)."""
    import skfmm

    fine = static_map.resolution_m
    res = factor * fine
    ph, pw = static_map.clearance_grid.shape
    h, w = -(-ph // factor), -(-pw // factor)
    jj, ii = np.indices((h, w))
    # block (J, I) centre: fine padded index I f + (f - 1) / 2, local (index - 0.5) x fine
    local = np.stack([(ii * factor + (factor - 1) / 2.0 - 0.5) * fine,
                      (jj * factor + (factor - 1) / 2.0 - 0.5) * fine], axis=-1)
    centres = static_map.to_world(local)
    sdf = static_map.clearance_m(centres) if factor > 1 else static_map.clearance_grid
    straight = np.hypot(centres[..., 0] - goal_xy[0], centres[..., 1] - goal_xy[1])
    r0 = SOURCE_RADIUS_CELLS * res
    # the source disc is always open: the goal itself is checked to fit the robot
    traversable = (sdf >= radius_m - CLEARANCE_TOLERANCE_M) | (straight <= r0)
    phi = np.ma.MaskedArray(straight - r0, mask=~traversable)
    marched = skfmm.distance(phi, dx=res, order=2)
    out = np.where(np.ma.getmaskarray(marched), np.inf, np.ma.getdata(marched) + r0)
    out = np.where(straight <= r0, straight, out)
    finite = np.isfinite(out)
    if not finite.any():
        return out
    fill_cells = 3.0
    dist, (nj, ni) = ndimage.distance_transform_edt(~finite, return_indices=True)
    near = (~finite) & (dist <= fill_cells)
    out[near] = out[nj[near], ni[near]] + dist[near] * res
    return out
