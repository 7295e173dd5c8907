"""The static world: map_server maps, occupancy grids, shapes, clearance, rays and the geodesic
distance, each against hand-computed values or properties."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from rlslm_ros.core.world import (
    GEODESIC_SLACK_M,
    MAX_MAP_CELLS,
    OCCUPIED,
    UNKNOWN,
    GeodesicField,
    MapError,
    Obstacle,
    StaticMap,
    obstacle_from_dict,
)

RES = 0.05


def write_map(tmp_path, pixels, **fields):
    """A map_server YAML + PGM pair; ``pixels`` row 0 is the image's top row."""
    image = tmp_path / "m.pgm"
    Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode="L").save(image)
    meta = {"image": "m.pgm", "resolution": 0.1, "origin": [-1.0, 2.0, 0.0], **fields}
    text = "\n".join(f"{k}: {v}" for k, v in meta.items())
    (tmp_path / "m.yaml").write_text(text + "\n")
    return tmp_path / "m.yaml"


# --------------------------------------------------------------------------------------- map_server
def test_map_server_trinary_thresholds_and_row_order(tmp_path):
    # occupancy p = 1 - v/255: 0 -> 1.0 (occupied), 254 -> 0.004 (free), 205 -> 0.196,
    # 128 -> 0.498 (between the thresholds: unknown)
    pixels = [[0, 254, 205, 128]]  # one row
    m = StaticMap.from_yaml(write_map(tmp_path, pixels, occupied_thresh=0.65, free_thresh=0.25))
    assert m.data.tolist() == [[OCCUPIED, 0, 0, UNKNOWN]]  # 0.196 < 0.25: free, as map_server reads it
    m = StaticMap.from_yaml(write_map(tmp_path, pixels, occupied_thresh=0.65, free_thresh=0.196))
    assert m.data.tolist() == [[OCCUPIED, 0, UNKNOWN, UNKNOWN]]
    two_rows = [[0, 0], [254, 254]]  # top row occupied
    m = StaticMap.from_yaml(write_map(tmp_path, two_rows))
    assert m.data[0].tolist() == [0, 0] and m.data[1].tolist() == [OCCUPIED, OCCUPIED]  # the top is the last row
    assert m.origin_xy_m == (-1.0, 2.0) and m.resolution_m == 0.1
    assert m.bounds() == pytest.approx((-1.0, 2.0, -0.8, 2.2))


def test_map_server_negate_and_scale(tmp_path):
    m = StaticMap.from_yaml(write_map(tmp_path, [[0, 254]], negate=1))
    assert m.data.tolist() == [[0, OCCUPIED]]
    # scale: p = 1 - 153/255 = 0.4 lies between 0.25 and 0.65 -> round(100 * 0.15 / 0.4) = 38
    m = StaticMap.from_yaml(write_map(tmp_path, [[153]], mode="scale", occupied_thresh=0.65, free_thresh=0.25))
    assert m.data.tolist() == [[38]]


@pytest.mark.parametrize("fields, reason", [
    ({"mode": "fancy"}, "field 'mode'"),
    ({"origin": [0, 0]}, "field 'origin'"),
    ({"image": "missing.pgm"}, "does not exist"),
    ({"resolution": 0}, "resolution must be a finite number > 0"),
    ({"origin": "[.nan, 0, 0]"}, "origin must be finite"),
])
def test_bad_map_yaml_is_one_line(tmp_path, fields, reason):
    with pytest.raises(MapError) as caught:
        StaticMap.from_yaml(write_map(tmp_path, [[254]], **fields))
    assert reason in str(caught.value) and "\n" not in str(caught.value)


# ------------------------------------------------------------------------------------ messages
def test_occupancy_grid_checks_every_field():
    ok = StaticMap.from_occupancy_grid(3, 2, 0.5, -4.0, 7.0, 0.0, [0, 0, 100, -1, 0, 0])
    assert ok.data.tolist() == [[0, 0, 100], [-1, 0, 0]]
    with pytest.raises(MapError, match="data holds 5 values, but width x height is 3 x 2 = 6"):
        StaticMap.from_occupancy_grid(3, 2, 0.5, 0.0, 0.0, 0.0, [0] * 5)
    with pytest.raises(MapError, match="exceed the limit"):
        StaticMap.from_occupancy_grid(4000, 4000, 0.05, 0.0, 0.0, 0.0, np.zeros(4000 * 4000, np.int8))
    with pytest.raises(MapError, match="resolution"):
        StaticMap.from_occupancy_grid(1, 1, 0.0, 0.0, 0.0, 0.0, [0])
    with pytest.raises(MapError, match="origin must be finite"):
        StaticMap.from_occupancy_grid(1, 1, 0.1, math.nan, 0.0, 0.0, [0])
    with pytest.raises(MapError, match="-1..100"):
        StaticMap.from_occupancy_grid(1, 1, 0.1, 0.0, 0.0, 0.0, [101])
    assert 4000 * 4000 > MAX_MAP_CELLS


# ------------------------------------------------------------------------------------ clearance
def test_room_clearance_is_the_distance_to_the_walls():
    room = StaticMap.room(10.0, 5.0, RES)
    pts = np.array([[1.0, 2.5], [5.0, 0.3], [9.9, 4.9], [5.0, 2.5], [0.2, 0.2]])
    np.testing.assert_allclose(room.clearance_m(pts), [1.0, 0.3, 0.1, 2.5, 0.2], atol=1e-9)
    assert room.clearance_m(np.array([-0.1, 2.5])) < 0  # inside the wall
    assert room.clearance_m(np.array([-50.0, 2.5])) < 0  # outside the map: blocked


def test_clearance_to_a_rotated_map_and_a_far_origin():
    # The same room, its grid turned 90 degrees and moved 1000 m away: the same clearances.
    room = StaticMap.room(10.0, 5.0, RES)
    moved = room.transformed(-1000.0, 250.0, quarter_turns=1)
    pts = np.array([[1.0, 2.5], [5.0, 0.3], [3.3, 4.1]])
    turned = np.stack([-pts[:, 1], pts[:, 0]], axis=1) + [-1000.0, 250.0]
    np.testing.assert_allclose(moved.clearance_m(turned), room.clearance_m(pts), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 10.0), st.floats(0.0, 5.0), st.floats(0.0, 10.0), st.floats(0.0, 5.0))
def test_clearance_is_one_lipschitz(x0, y0, x1, y1):
    room = _desk_room()
    a, b = np.array([x0, y0]), np.array([x1, y1])
    gap = abs(float(room.clearance_m(a)) - float(room.clearance_m(b)))
    assert gap <= np.linalg.norm(a - b) + 1e-9


def _desk_room() -> StaticMap:
    desk = Obstacle("rectangle", center=(5.0, 2.5), size=(2.0, 1.0), yaw_rad=0.3)
    return StaticMap.from_obstacles([desk], base=StaticMap.room(10.0, 5.0, RES))


def test_shapes_rasterise_by_cell_centre():
    circle = Obstacle("circle", center=(2.0, 2.0), radius_m=0.5)
    m = StaticMap.from_obstacles([circle], RES, bounds=(0.0, 0.0, 4.0, 4.0))
    centres = m.cell_centres()
    inside = np.linalg.norm(centres - [2.0, 2.0], axis=-1) <= 0.5
    np.testing.assert_array_equal(m.blocked, inside)
    wall = obstacle_from_dict({"type": "wall", "points": [[0, 1], [4, 1]], "thickness": 0.2})
    m = StaticMap.from_obstacles([wall], RES, bounds=(0.0, 0.0, 4.0, 2.0))
    assert m.blocked[:, 40].sum() == 4  # 0.2 m of 5 cm cells across the wall at x = 2
    with pytest.raises(MapError, match="radius must be > 0"):
        Obstacle("circle", radius_m=0.0)


# ----------------------------------------------------------------------------------- segments, rays
def test_a_disc_sweep_touching_the_wall_is_not_free():
    room = StaticMap.room(10.0, 5.0, RES)
    a = np.array([[1.0, 0.31], [1.0, 0.29], [1.0, 2.5]])
    b = np.array([[9.0, 0.31], [9.0, 0.29], [1.0, 4.8]])
    assert room.segments_free(a, b, 0.3).tolist() == [True, False, False]


def test_rays_stop_where_the_disc_meets_a_wall():
    room = StaticMap.room(10.0, 5.0, RES)
    yaws = np.array([math.pi, 0.0, math.pi / 2, -math.pi / 2])
    free = room.ray_free_m(np.array([1.0, 2.5]), yaws, 0.3, 3.6)
    # west: the disc meets x = 0 after 0.7 m; east: capped; north and south: 2.5 - 0.3 = 2.2 m
    np.testing.assert_allclose(free, [0.7, 3.6, 2.2, 2.2], atol=RES / 2)


# -------------------------------------------------------------------------------------- polygons
def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_obstacle_polygons_keep_the_blocked_side_on_the_left():
    polys = _desk_room().obstacle_polygons()
    areas = sorted(_area(p) for p in polys)
    assert len(polys) == 2
    assert areas[0] < 0 and areas[-1] > 0  # the room's outline clockwise, the desk counter-clockwise
    assert areas[-1] == pytest.approx(2.0, rel=0.1)  # the desk's 2 m x 1 m


# -------------------------------------------------------------------------------------- geodesic
def test_geodesic_goes_through_the_door():
    # Two rooms side by side, a wall [5.0, 5.3] x [0, 4] and [5.3, 5.8]..: a door at y in [4, 5.8].
    wall = [Obstacle("rectangle", center=(5.15, 2.0), size=(0.3, 4.0)),
            Obstacle("rectangle", center=(5.15, 7.9), size=(0.3, 4.2))]
    m = StaticMap.from_obstacles(wall, base=StaticMap.room(10.3, 10.0, RES))
    goal = np.array([8.0, 2.0])
    field = GeodesicField(m, goal, 0.3)
    start = np.array([2.0, 2.0])
    # The shortest path of a 0.3 m disc: tangent to the 0.3 m circles around the wall's corners
    # (5.0, 4.0) and (5.3, 4.0), over the wall's 0.3 m top, then tangent down to the goal.
    r = 0.3
    c1, c2 = np.array([5.0, 4.0]), np.array([5.3, 4.0])
    d1, d2 = float(np.linalg.norm(start - c1)), float(np.linalg.norm(goal - c2))
    # the upper tangent points' angles on each circle, and the arcs from them to the circles' tops
    touch1 = math.atan2(*(start - c1)[::-1]) % (2 * math.pi) - math.acos(r / d1)
    touch2 = math.atan2(*(goal - c2)[::-1]) + math.acos(r / d2)
    total = (math.sqrt(d1**2 - r**2) + r * (touch1 - math.pi / 2) + 0.3 + r * (math.pi / 2 - touch2)
             + math.sqrt(d2**2 - r**2))
    assert total == pytest.approx(7.66, abs=0.01)
    d = float(field.distance_m(start))
    # D = max(straight, marched - 0.15 m slack); the march (on 10 cm cells, which keep a little
    # farther from corners than the disc must) is within 3% of the true length
    assert total - 0.15 - 0.03 * total <= d <= total - 0.15 + 0.03 * total
    assert d > float(np.linalg.norm(goal - start)) + 1.0  # 6 m straight through the wall
    assert float(field.distance_m(np.array([7.0, 3.0]))) == pytest.approx(math.hypot(1.0, 1.0), abs=1e-9)
    direction = field.descent_direction(start)
    assert direction[1] > 0.3  # toward the door, not into the wall
    closed = StaticMap.from_obstacles([Obstacle("rectangle", center=(5.15, 5.0), size=(0.3, 10.0))],
                                      base=StaticMap.room(10.3, 10.0, RES))
    assert not GeodesicField(closed, goal, 0.3).reachable(start)


def test_geodesic_refuses_a_goal_in_a_wall_and_is_straight_in_free_space():
    room = StaticMap.room(10.0, 5.0, RES)
    with pytest.raises(MapError, match="inside a wall"):
        GeodesicField(room, [-0.1, 1.0], 0.3)
    with pytest.raises(MapError, match="closer than the robot's radius"):
        GeodesicField(room, [0.2, 1.0], 0.3)
    free = GeodesicField(None, [3.0, 4.0], 0.3)
    assert float(free.distance_m(np.zeros(2))) == 5.0
    np.testing.assert_allclose(free.descent_direction(np.zeros(2)), [0.6, 0.8])


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 9.5), st.floats(0.5, 4.5), st.floats(-0.4, 0.4), st.floats(-0.4, 0.4))
def test_geodesic_is_one_lipschitz_and_never_below_the_straight_line(x, y, dx, dy):
    field = _desk_field()
    a, b = np.array([x, y]), np.array([x + dx, y + dy])
    da, db = field.distance_m(a), field.distance_m(b)
    if np.isfinite(da) and np.isfinite(db):
        assert abs(float(da) - float(db)) <= math.hypot(dx, dy) + 0.02  # interpolation, a fraction of a cell
        assert float(da) >= float(np.linalg.norm(a - field.goal_xy)) - 1e-9


@settings(max_examples=30, deadline=None)
@given(st.floats(-1.0, 11.0), st.floats(-1.0, 6.0))
def test_geodesic_queries_interpolate_the_marched_grid(x, y):
    # independent reference: scipy's bilinear interpolation of the marched grid at the point's
    # continuous index (inf off the grid or next to an unreachable block), then the straight-line floor
    from scipy.interpolate import RegularGridInterpolator

    field = _desk_field()
    ox, oy, c, s, res, offset = field.index_affine()
    u = (c * (x - ox) + s * (y - oy)) / res + offset
    v = (-s * (x - ox) + c * (y - oy)) / res + offset
    h, w = field.grid.shape
    straight = math.hypot(x - field.goal_xy[0], y - field.goal_xy[1])
    if 0 <= u <= w - 1 and 0 <= v <= h - 1:
        j0, i0 = min(int(v), h - 2), min(int(u), w - 2)
        block = field.grid[j0:j0 + 2, i0:i0 + 2]
        marched = (float(RegularGridInterpolator((np.arange(h), np.arange(w)), field.grid)([v, u])[0])
                   if np.all(np.isfinite(block)) else math.inf)
    else:
        marched = math.inf
    expected = max(straight, marched - GEODESIC_SLACK_M) if math.isfinite(marched) else math.inf
    got = field.distance_m(np.array([[x, y]]))
    assert got.shape == (1,)
    assert float(got[0]) == pytest.approx(expected, abs=1e-9) if math.isfinite(expected) else math.isinf(got[0])
    # the descent direction: central differences of D over half a map cell, as a unit vector
    eps = 0.5 * field.map.resolution_m
    with np.errstate(invalid="ignore"):  # inf - inf beside unreachable blocks
        grad = np.array([float(field.distance_m(np.array([x + eps, y])) - field.distance_m(np.array([x - eps, y]))),
                         float(field.distance_m(np.array([x, y + eps])) - field.distance_m(np.array([x, y - eps])))])
    direction = field.descent_direction(np.array([x, y]))
    if np.all(np.isfinite(grad)) and np.linalg.norm(grad) > 0:
        np.testing.assert_allclose(direction, -grad / np.linalg.norm(grad), atol=1e-12)
    else:
        to_goal = field.goal_xy - [x, y]
        np.testing.assert_allclose(direction, to_goal / np.linalg.norm(to_goal), atol=1e-12)


_FIELD = {}


def _desk_field() -> GeodesicField:
    if "desk" not in _FIELD:
        _FIELD["desk"] = GeodesicField(_desk_room(), [9.0, 2.5], 0.3)
    return _FIELD["desk"]


def test_a_map_without_a_free_cell_is_blocked_everywhere_without_nan():
    unknown = StaticMap(np.full((20, 30), UNKNOWN, dtype=np.int8), 0.1)
    clearance = unknown.clearance_m(np.array([[1.0, 1.0], [-5.0, 3.0], [100.0, 100.0]]))
    assert np.all(np.isfinite(clearance)) and np.all(clearance < 0)
    assert not unknown.segments_free(np.array([1.0, 1.0]), np.array([2.0, 1.0]), 0.3)
    assert unknown.ray_free_m(np.array([1.0, 1.0]), np.array([0.0]), 0.3, 3.0).tolist() == [0.0]
