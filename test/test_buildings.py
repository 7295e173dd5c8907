"""Building scenes: valid, seeded, and their walls, doors and aisles as specified (measured on the maps)."""

import math
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from rlslm_ros.core.buildings import (
    BUILDING_KINDS,
    EVAL_SEEDS,
    PAPER_ROOM,
    TRAIN_SEEDS,
    BuildingConfig,
    BuildingSampler,
    building_kind,
    building_scene,
    building_suite,
    corridor_scene,
    passable,
)
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.random_scenes import random_scene
from rlslm_ros.core.scenario import load_scenarios, save_scenarios
from rlslm_ros.core.world import FREE, OCCUPIED, UNKNOWN, StaticMap

SEEDS = range(30)
SHIPPED = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "buildings"
# Half a cell of a 5 cm map, plus the half-cell steps of StaticMap.ray_free_m (m).
RAY_TOL_M = 0.06
RAY_RANGE_M = 30.0


@cache
def scenes(kind: str) -> tuple:
    return tuple(building_scene(s, kind) for s in SEEDS)


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two polygons that do not overlap: the least vertex-to-edge distance."""
    best = np.inf
    for pts, poly in ((a, b), (b, a)):
        u, v = poly, np.roll(poly, -1, axis=0)  # edges u -> v
        d = v - u
        t = np.clip(np.einsum("pek,ek->pe", pts[:, None, :] - u[None], d) / np.einsum("ek,ek->e", d, d), 0.0, 1.0)
        closest = u[None] + t[..., None] * d[None]
        best = min(best, float(np.min(np.linalg.norm(pts[:, None, :] - closest, axis=-1))))
    return best


def _across(world: StaticMap, xy) -> tuple[float, float]:
    """Free run (m) through a point along x and along y (axis-aligned buildings): (x, y)."""
    rays = world.ray_free_m(np.asarray(xy, float), [0.0, math.pi, math.pi / 2, -math.pi / 2], 0.0, RAY_RANGE_M)
    return float(rays[0] + rays[1]), float(rays[2] + rays[3])


def _door_centre(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The middle of a door between two wall pieces: the mean of the facing edges' corners."""
    near_a = sorted(a, key=lambda v: min(np.hypot(*(v - w)) for w in b))[:2]
    near_b = sorted(b, key=lambda v: min(np.hypot(*(v - w)) for w in a))[:2]
    return np.mean(near_a + near_b, axis=0)


def _door(sc) -> tuple[float, np.ndarray]:
    """(width, centre) of a doorway scene's door, from its wall pieces (the closest two shapes)."""
    polys = [o.outline() for o in sc.obstacles]
    gaps = [(_gap(a, b), i, j) for i, a in enumerate(polys) for j, b in enumerate(polys) if i < j]
    width, i, j = min(g for g in gaps if g[0] > 1e-6)
    return width, _door_centre(polys[i], polys[j])


def _wall_distance(sc, xy) -> float:
    room = sc.room
    return min(xy[0], room.width_m - xy[0], xy[1], room.height_m - xy[1])


@pytest.mark.parametrize("kind", BUILDING_KINDS)
def test_every_kind_gives_valid_scenes(kind):
    cfg = BuildingConfig()
    for seed, sc in zip(SEEDS, scenes(kind), strict=True):
        assert sc.validate() is sc
        assert sc.name == f"{kind}_{seed}"
        assert sc.static_map is not None and sc.static_map.resolution_m == 0.05
        assert len(sc.persons) <= cfg.max_persons
        assert sc.crowd == CrowdParams()
        assert sc.geodesic().reachable(np.asarray(sc.start))
        if kind != "free":  # random_scene's scenes, as they are
            assert passable(sc), sc.name
            xy = np.array([[p.x, p.y] for p in sc.persons]).reshape(-1, 2)
            assert np.all(sc.static_map.clearance_m(xy) >= cfg.person_wall_gap_m), sc.name
    counts = [len(sc.persons) for sc in scenes(kind)]
    limits = {"room_near_walls": (0, 8), "corridor": (0, 6), "doorway": (1, 5), "office": (1, 6),
              "lobby": (0, 10), "free": (0, 8)}[kind]
    assert limits[0] <= min(counts) and max(counts) <= limits[1]
    assert max(counts) > min(counts)


@pytest.mark.parametrize("kind", BUILDING_KINDS)
def test_same_seed_same_scene_and_map(kind):
    a, b = building_scene(3, kind), building_scene(3, kind)
    assert a == b
    assert np.array_equal(a.static_map.data, b.static_map.data)
    assert a.static_map.origin_xy_m == b.static_map.origin_xy_m
    assert a != scenes(kind)[4]


def test_kinds_draw_from_their_own_streams_and_the_kind_from_the_seed():
    assert building_scene(5, "corridor").start != building_scene(5, "doorway").start
    cfg = BuildingConfig(kind_weights=(0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    assert building_scene(7, cfg=cfg) == building_scene(7, "corridor", cfg)
    drawn = [building_kind(s) for s in range(300)]
    assert set(drawn) == set(BUILDING_KINDS)
    assert building_scene(11) == building_scene(11, building_kind(11))


def test_free_scenes_are_todays_random_scenes():
    for seed in (0, 1, 2):
        assert building_scene(seed, "free") == replace(random_scene(seed), name=f"free_{seed}")


def test_corridor_width_and_length_measured_on_the_map():
    shapes = set()
    for sc in scenes("corridor"):
        world = sc.static_map
        widths = []
        for end in (sc.start, sc.goal):
            runs = sorted(_across(world, end))
            widths.append(runs[0])
            assert runs[1] >= 4.0  # along the corridor
        assert abs(widths[0] - widths[1]) <= RAY_TOL_M  # one width everywhere
        assert 1.6 - RAY_TOL_M <= widths[0] <= 3.0 + RAY_TOL_M, sc.description
        room = sc.room
        if not sc.obstacles:  # straight: a room one corridor wide
            shapes.add("straight")
            assert 1.6 <= min(room.width_m, room.height_m) <= 3.0
            assert 12.0 - 0.05 <= max(room.width_m, room.height_m) <= 25.0 + 0.05
            mid = ((sc.start[0] + sc.goal[0]) / 2, (sc.start[1] + sc.goal[1]) / 2)
            assert float(world.clearance_m(np.asarray(mid))) <= min(room.width_m, room.height_m) / 2 + 1e-9
        else:  # L-shaped: the corner block leaves two legs; the way bends
            shapes.add("L")
            assert len(sc.obstacles) == 1
            assert sc.geodesic().distance_m(np.asarray(sc.start)) > sc.straight_distance_m + 1.0
            assert 12.0 - 0.1 <= room.width_m + room.height_m - widths[0] <= 25.0 + 0.1
    assert shapes == {"straight", "L"}


def test_corridor_people_stand_along_the_walls_and_leave_a_way():
    cfg = BuildingConfig()
    by_wall = total = 0
    for sc in scenes("corridor"):
        assert passable(sc)
        xy = np.array([[p.x, p.y] for p in sc.persons]).reshape(-1, 2)
        clear = sc.static_map.clearance_m(xy)
        by_wall += int(np.sum(clear <= cfg.person_wall_gap_m + cfg.corridor_wall_gap_m[1] + 0.05))
        total += len(xy)
    assert total > 40 and by_wall >= 0.6 * total  # singles and pairs stand against a wall


def test_corridor_rejects_and_redraws_until_the_people_leave_a_gap():
    cfg = BuildingConfig(corridor_width_m=(1.6, 1.6), corridor_persons=(6, 6), l_shape_share=0.0)
    for seed in range(5):
        sc = corridor_scene(np.random.default_rng([seed, 9]), f"narrow_{seed}", cfg)
        assert passable(sc) and min(_across(sc.static_map, sc.start)) == pytest.approx(1.6, abs=RAY_TOL_M)


def test_doorway_door_width_on_the_obstacles_and_the_map():
    for sc in scenes("doorway"):
        assert all(o.kind == "rectangle" for o in sc.obstacles)
        door, mid = _door(sc)
        assert 0.9 - 1e-6 <= door <= 1.2 + 1e-6, sc.description
        # on the map: the free run through the door's middle along the wall is the door
        along, through = sorted(_across(sc.static_map, mid), key=lambda r: abs(r - door))
        assert along == pytest.approx(door, abs=RAY_TOL_M), sc.description
        assert through >= 2 * 5.0 * 0.9  # into both rooms


def test_doorway_start_and_goal_in_different_rooms_and_the_wall_in_the_way():
    detours = []
    for sc in scenes("doorway"):
        assert sc.straight_distance_m >= 5.0
        d = float(sc.geodesic().distance_m(np.asarray(sc.start)))
        assert np.isfinite(d)
        detours.append(d - sc.straight_distance_m)
    assert np.mean(np.array(detours) > 1.0) > 0.6


def test_doorway_person_stands_near_the_door():
    for sc in scenes("doorway"):
        _, centre = _door(sc)
        assert any(0.5 - 1e-6 <= math.dist((p.x, p.y), centre) <= 2.0 + 1e-6 for p in sc.persons), sc.name


def test_office_aisles_between_furniture_and_to_the_walls():
    cfg = BuildingConfig()
    for sc in scenes("office"):
        polys = [o.outline() for o in sc.obstacles]
        n = len(polys)
        dist = np.array([[0.0 if i == j else _gap(polys[i], polys[j]) for j in range(n)] for i in range(n)])
        # the furniture of one row or island stands within 0.5 m of each other (chairs 0.15-0.3 m
        # from their desks): those are the units; between units and to the walls, the aisles
        _, labels = connected_components(csr_matrix(dist < 0.5), directed=False)
        for i in range(n):
            for j in range(n):
                if labels[i] != labels[j]:
                    assert dist[i, j] >= cfg.aisle_m - 1e-6, sc.name
            assert min(_wall_distance(sc, v) for v in polys[i]) >= cfg.aisle_m - 1e-6, sc.name
        # on the map: a disc 0.8 m across reaches every aisle (the free space it fits is one piece)
        grid = sc.static_map.clearance_grid >= 0.4
        assert ndimage.label(grid)[1] == 1, sc.name
        for end in (sc.start, sc.goal):
            assert float(sc.static_map.clearance_m(np.asarray(end))) >= 0.4 - 1e-9
    desks = [sum(o.kind == "rectangle" and max(o.size) >= 1.2 for o in sc.obstacles) for sc in scenes("office")]
    assert 4 <= min(desks) and max(desks) <= 10


def test_office_people_sit_or_stand_at_desks_facing_them():
    for sc in scenes("office"):
        desks = [o for o in sc.obstacles if o.kind == "rectangle" and max(o.size) >= 1.2]
        for p in sc.persons:
            desk = min(desks, key=lambda d: math.dist(d.center, (p.x, p.y)))
            to_desk = math.atan2(desk.center[1] - p.y, desk.center[0] - p.x)
            assert math.cos(to_desk - p.yaw) > 0.9, sc.name  # faces its desk (within the jitter)
            # desk centre to seat: half a desk's depth + gap + half a chair (+ a standing step)
            assert math.dist(desk.center, (p.x, p.y)) <= 0.4 + 0.3 + 0.275 + 0.3 + 1e-9


def test_lobby_pillars_and_endpoints_across():
    for sc in scenes("lobby"):
        assert 12.0 - 0.05 <= min(sc.room.width_m, sc.room.height_m)
        assert max(sc.room.width_m, sc.room.height_m) <= 20.0 + 0.05
        assert 3 <= len(sc.obstacles) <= 9
        for o in sc.obstacles:
            size = o.radius_m if o.kind == "circle" else o.size[0] / 2
            assert 0.3 <= size <= 0.6
        across = max(abs(sc.goal[0] - sc.start[0]) / sc.room.width_m, abs(sc.goal[1] - sc.start[1]) / sc.room.height_m)
        assert across >= 1 - 2 * 2.0 / 12.0


def test_room_near_walls_share_and_distances():
    def near(sc):
        return [0.3 <= float(sc.static_map.clearance_m(np.asarray(p))) <= 0.8 for p in (sc.start, sc.goal)]
    for sc in scenes("room_near_walls"):
        assert sc.room == PAPER_ROOM and sc.straight_distance_m >= 5.0
        for p, is_near in zip((sc.start, sc.goal), near(sc), strict=True):
            assert is_near or _wall_distance(sc, p) >= 1.0
    share = np.mean([any(near(sc)) for sc in scenes("room_near_walls")])
    assert abs(share - BuildingConfig().near_wall_share) <= 0.25
    always = BuildingConfig(near_wall_share=1.0)
    never = BuildingConfig(near_wall_share=0.0)
    assert all(any(near(building_scene(s, "room_near_walls", always))) for s in range(8))
    assert not any(any(near(building_scene(s, "room_near_walls", never))) for s in range(8))


def test_offset_moves_the_building_cell_for_cell():
    dx, dy = -37.3, 12.71
    moved_cfg = BuildingConfig(offset_m=(dx, dy))
    for kind in BUILDING_KINDS:
        here, there = building_scene(2, kind), building_scene(2, kind, moved_cfg)
        assert there.room is None and len(there.obstacles) == len(here.obstacles) + 4
        assert there.start == pytest.approx((here.start[0] + dx, here.start[1] + dy))
        assert np.allclose([(p.x - dx, p.y - dy, p.yaw) for p in there.persons],
                           [(p.x, p.y, p.yaw) for p in here.persons])
        # the walls are where they were: same clearances at the scene's points and around them
        pts = np.array([here.start, here.goal] + [(p.x, p.y) for p in here.persons])
        pts = np.concatenate([pts, pts + 0.37, pts - [0.21, 0.0]])
        assert there.static_map.clearance_m(pts + [dx, dy]) == pytest.approx(here.static_map.clearance_m(pts),
                                                                              abs=1e-6)
        assert there.static_map.origin_xy_m != (0.0, 0.0)


def test_yaml_round_trip_gives_the_same_scene_and_map(tmp_path):
    cfgs = [BuildingConfig(), BuildingConfig(offset_m=(4.2, -3.35), moving_share=1.0)]
    for k, cfg in enumerate(cfgs):
        generated = [building_scene(s, kind, cfg) for s, kind in enumerate(BUILDING_KINDS)]
        path = save_scenarios(generated, tmp_path / f"buildings_{k}.yaml")
        loaded = load_scenarios(path)
        for a, b in zip(generated, loaded, strict=True):
            assert a == b
            assert a.to_dict() == b.to_dict()
            assert np.array_equal(a.static_map.data, b.static_map.data), a.name
            assert a.static_map.origin_xy_m == b.static_map.origin_xy_m


def test_walking_share_gives_goals_in_sight_and_leaves_the_building_as_it_was():
    cfg = BuildingConfig(moving_share=1.0)
    for kind in BUILDING_KINDS:
        for seed in range(3):
            still, walking = building_scene(seed, kind), building_scene(seed, kind, cfg)
            assert (still.start, still.goal, still.obstacles) == (walking.start, walking.goal, walking.obstacles)
            assert [(p.x, p.y) for p in still.persons] == [(p.x, p.y) for p in walking.persons]
            if not walking.persons:
                continue
            crowd = walking.crowd
            assert crowd.model == "orca" and 0.5 <= crowd.preferred_speed_mps <= 1.3
            goals = [p for p in walking.persons if p.goal is not None]
            assert len(goals) >= len(walking.persons) / 2
            for p in goals:
                assert math.dist((p.x, p.y), p.goal) >= cfg.moving_goal_min_m
                assert math.hypot(p.vx, p.vy) == pytest.approx(crowd.preferred_speed_mps)
                assert math.cos(math.atan2(p.vy, p.vx) - p.yaw) == pytest.approx(1.0)
                assert walking.static_map.segments_free(np.array([p.x, p.y]), np.asarray(p.goal), 0.25)
    none = BuildingConfig(moving_share=0.0, crowd=CrowdParams(model="social_force"))
    sc = building_scene(1, "lobby", none)
    assert sc.crowd.model == "social_force" and all(p.goal is None and not p.is_moving for p in sc.persons)


def test_person_cap_and_clear_failure():
    cap = BuildingConfig(max_persons=2)
    for kind in BUILDING_KINDS:
        assert all(len(building_scene(s, kind, cap).persons) <= 2 for s in range(3))
    impossible = BuildingConfig(doorway_room_m=(5.0, 5.0), door_corner_margin_m=2.5, max_attempts=3)
    with pytest.raises(RuntimeError, match="no valid scene in 3 attempts"):
        building_scene(0, "doorway", impossible)
    with pytest.raises(ValueError):
        building_scene(0, "castle")
    with pytest.raises(ValueError):
        BuildingConfig(kind_weights=(1.0, 1.0))
    with pytest.raises(ValueError):
        BuildingConfig(corridor_width_m=(3.0, 1.6))


def test_suite_and_sampler():
    suite = building_suite(6, kinds=("corridor", "office"))
    assert [sc.name for sc in suite] == [f"{'corridor' if i % 2 == 0 else 'office'}_{EVAL_SEEDS.start + i}"
                                         for i in range(6)]
    mixed = building_suite(4, first_seed=100)
    assert [sc.name for sc in mixed] == [f"{building_kind(100 + i)}_{100 + i}" for i in range(4)]
    sampler = BuildingSampler()
    sc = sampler(np.random.default_rng(0))
    seed = int(sc.name.rsplit("_", 1)[1])
    assert seed in TRAIN_SEEDS
    with pytest.raises(ValueError):
        BuildingSampler(seeds=range(EVAL_SEEDS.start, EVAL_SEEDS.start + 10))


def test_shipped_building_scenarios_load():
    files = sorted(SHIPPED.glob("*.yaml"))
    names = {f.name for f in files}
    assert {"office.yaml", "corridor.yaml", "two_rooms_door.yaml", "corridor_map.yaml"} <= names
    for f in files:
        if f.name.endswith("_map.yaml"):
            continue
        assert f.read_text().startswith("#")  # a header says what it shows
        loaded = load_scenarios(f)
        assert loaded
        for sc in loaded:
            assert sc.persons and sc.static_map is not None
            assert passable(sc), sc.name


def test_shipped_corridor_map_is_a_map_server_map():
    world = StaticMap.from_yaml(SHIPPED / "corridor_map.yaml")
    assert world.resolution_m == 0.05 and world.origin_xy_m == (-12.5, -3.0)
    values = set(np.unique(world.data).tolist())
    assert values == {FREE, OCCUPIED, UNKNOWN}  # unknown stays unknown (free_thresh 0.196)
    raw = (SHIPPED / "corridor_map.pgm").read_bytes()
    assert raw.startswith(b"P5\n")
    header = raw.split(b"\n", 4)
    width, height = (int(v) for v in header[2].split())
    pixels = np.frombuffer(raw[-width * height:], dtype=np.uint8)
    assert set(np.unique(pixels).tolist()) == {0, 205, 254}
    assert (width, height) == (world.width_cells, world.height_cells)
    # the corridor: 2 m wide on y = 0, the branch 1.6 m wide; the map frame is not at the origin
    assert _across(world, (0.0, 0.5))[1] == pytest.approx(2.0, abs=RAY_TOL_M)
    assert _across(world, (3.8, 3.0))[0] == pytest.approx(1.6, abs=RAY_TOL_M)
    scenes_ = load_scenarios(SHIPPED / "corridor.yaml")
    assert all(sc.map_file == "corridor_map.yaml" for sc in scenes_)
    assert np.array_equal(scenes_[0].static_map.data, world.data)


def test_shipped_door_is_one_metre():
    sc = load_scenarios(SHIPPED / "two_rooms_door.yaml")[0]
    assert _across(sc.static_map, (6.0, 3.0))[1] == pytest.approx(1.0, abs=RAY_TOL_M)
    assert float(sc.geodesic().distance_m(np.asarray(sc.start))) > sc.straight_distance_m + 0.3
