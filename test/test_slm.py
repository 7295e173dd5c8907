"""The SLM comfort field against hand-computed values and its geometric properties.

Reference values are written out here from the paper's printed formula, with angles taken
explicitly (atan2), not with the dot-product form that the code under test uses.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rlslm_ros.core.slm import SLMParams, comfort_field, discomfort, pair_influence

P = SLMParams()


def ref_body(m, n, theta, p=P):
    """I_human = m*max(cos th, 0) + n + c*ab/sqrt(a^2 cos^2 th + b^2 sin^2 th), th from the facing."""
    a, b = p.a_m, p.b_m
    i_ca = a * b / math.sqrt(a * a * math.cos(theta) ** 2 + b * b * math.sin(theta) ** 2)
    return m * max(math.cos(theta), 0.0) + n + p.c * i_ca


def ref_pair(agent_xy, agent_yaw, person_xy, person_yaw, p=P):
    """F' = min(I_a * I_p / d^2 / K, 1), each theta = bearing of the other body minus own yaw."""
    (ax, ay), (px, py) = agent_xy, person_xy
    d = math.hypot(ax - px, ay - py)
    if d == 0:
        return 1.0
    theta_p = math.atan2(ay - py, ax - px) - person_yaw
    theta_a = math.atan2(py - ay, px - ax) - agent_yaw
    f = ref_body(p.m_a, p.n_a, theta_a, p) * ref_body(p.m_p, p.n_p, theta_p, p) / d**2
    return min(f / p.k_norm, 1.0)


# --- hand-computed cases -------------------------------------------------------------------

def test_person_facing_agent_at_one_metre():
    # Person at the origin facing +x; agent 1 m in front, heading back at the person.
    # I_p = 0.438*1 + 0.630 + 1.430*0.175 = 1.31825 (I_CA = b straight ahead)
    # I_a = 0.321*1 + 0.856 + 1.430*0.175 = 1.42725
    # F' = 1.31825 * 1.42725 / 1^2 / 10.18 = 0.1848204...
    value = pair_influence([1.0, 0.0], math.pi, [0.0, 0.0], 0.0)
    assert value == pytest.approx(1.31825 * 1.42725 / 10.18, rel=1e-12)
    assert value == pytest.approx(0.18482, abs=1e-5)
    assert value == pytest.approx(ref_pair((1, 0), math.pi, (0, 0), 0.0), rel=1e-12)


def test_agent_behind_person():
    # Agent 1 m behind, walking toward the person's back: the person's HRSC is 0 (cos = -1).
    # I_p = 0 + 0.630 + 1.430*0.175 = 0.88025; I_a = 1.42725; F' = 0.88025*1.42725/10.18
    value = pair_influence([-1.0, 0.0], 0.0, [0.0, 0.0], 0.0)
    assert value == pytest.approx(0.88025 * 1.42725 / 10.18, rel=1e-12)
    assert value == pytest.approx(0.123412, abs=1e-6)
    front = pair_influence([1.0, 0.0], math.pi, [0.0, 0.0], 0.0)
    assert front > value


def test_agent_at_shoulder():
    # Agent 1 m to the person's left (+y), heading at the person: person cos = 0, I_CA = a.
    # I_p = 0.630 + 1.430*0.285 = 1.03755; I_a = 1.42725
    value = pair_influence([0.0, 1.0], -math.pi / 2, [0.0, 0.0], 0.0)
    assert value == pytest.approx(1.03755 * 1.42725 / 10.18, rel=1e-12)
    # Walking past the shoulder along +x: the agent's own cos = 0 too, I_a = 0.856 + 1.43*0.285.
    passing = pair_influence([0.0, 1.0], 0.0, [0.0, 0.0], 0.0)
    assert passing == pytest.approx(1.03755 * 1.26355 / 10.18, rel=1e-12)


def test_inverse_square_falloff():
    near = pair_influence([1.0, 0.0], math.pi, [0.0, 0.0], 0.0)
    far = pair_influence([2.0, 0.0], math.pi, [0.0, 0.0], 0.0)
    assert far == pytest.approx(near / 4, rel=1e-12)


def test_saturation_as_distance_goes_to_zero():
    # F/K = 1 at d* = sqrt(1.31825 * 1.42725 / 10.18) = 0.429907 m for the facing pair.
    d_star = math.sqrt(1.31825 * 1.42725 / 10.18)
    assert d_star == pytest.approx(0.429907, abs=1e-6)
    assert pair_influence([1.01 * d_star, 0.0], math.pi, [0, 0], 0.0) < 1.0
    assert pair_influence([0.99 * d_star, 0.0], math.pi, [0, 0], 0.0) == 1.0
    for d in (0.1, 1e-3, 1e-9, 1e-15, 0.0):
        value = pair_influence([d, 0.0], math.pi, [0.0, 0.0], 0.0)
        assert value == 1.0 and np.isfinite(value)
    grid = comfort_field([0.0, 0.05], [0.0], [[0.0, 0.0, 0.0]], 0.0)
    assert grid[0, 0] == 1.0 and np.all(np.isfinite(grid))


@pytest.mark.parametrize(
    "component, i_person, i_agent",
    [
        # facing pair at 1 m (cos = 1 for both, I_CA = b):
        ("hrsc", 0.630 + 1.430 * 0.175, 0.856 + 1.430 * 0.175),  # m = 0
        ("hisc", 0.438 + 1.430 * 0.175, 0.321 + 1.430 * 0.175),  # n = 0
        ("cac", 0.438 + 0.630, 0.321 + 0.856),  # c = 0
    ],
)
def test_ablations_facing_pair(component, i_person, i_agent):
    params = P.without(component)
    value = pair_influence([1.0, 0.0], math.pi, [0.0, 0.0], 0.0, params)
    assert value == pytest.approx(i_person * i_agent / 10.18, rel=1e-12)


def test_ablation_without_hrsc_is_orientation_blind():
    params = P.without("hrsc")
    front = pair_influence([1.0, 0.0], math.pi, [0.0, 0.0], 0.0, params)
    behind = pair_influence([-1.0, 0.0], 0.0, [0.0, 0.0], 0.0, params)
    assert front == pytest.approx(behind, rel=1e-12)
    # At the shoulder the CAC still differs (a vs b), and HISC is unchanged.
    shoulder = pair_influence([0.0, 1.0], -math.pi / 2, [0.0, 0.0], 0.0, params)
    assert shoulder == pytest.approx((0.630 + 1.430 * 0.285) * (0.856 + 1.430 * 0.175) / 10.18, rel=1e-12)


def test_params_variants_and_errors():
    assert SLMParams.variant("full") == P
    assert SLMParams.variant("wo_hrsc") == P.without("hrsc")
    assert SLMParams.variant("w/o-cac") == P.without("cac")
    with pytest.raises(ValueError, match="unknown SLM component"):
        P.without("xyz")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k_norm"):
        SLMParams(k_norm=0.0)
    with pytest.raises(ValueError, match="finite"):
        SLMParams(c=float("nan"))


# --- the grid ---------------------------------------------------------------------------------

def test_zero_persons_give_zero_field():
    field = comfort_field(np.linspace(0, 15, 31), np.linspace(0, 15, 21), np.zeros((0, 3)), face_point_xy=(7.0, 7.0))
    assert field.shape == (21, 31) and not field.any()
    assert not comfort_field([1.0], [1.0], [], 0.0).any()


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_raises(bad):
    xs = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="finite"):
        comfort_field(xs, xs, [[bad, 0.0, 0.0]], 0.0)
    with pytest.raises(ValueError, match="finite"):
        comfort_field(np.r_[xs, bad], xs, [[0.5, 0.5, 0.0]], 0.0)
    with pytest.raises(ValueError, match="finite"):
        comfort_field(xs, xs, [[0.5, 0.5, 0.0]], face_point_xy=(bad, 1.0))
    with pytest.raises(ValueError, match="finite"):
        pair_influence([bad, 0.0], 0.0, [0.0, 0.0], 0.0)


def test_bad_shapes_raise():
    xs = np.linspace(0, 1, 4)
    with pytest.raises(ValueError, match="persons must have shape"):
        comfort_field(xs, xs, [[1.0, 2.0, 3.0, 4.0]], 0.0)
    with pytest.raises(ValueError, match="agent_yaw_rad must be"):
        comfort_field(xs, xs, [[0.5, 0.5, 0.0]], np.zeros((3, 3)))


def test_grid_matches_pointwise_formula_in_every_heading_mode():
    rng = np.random.default_rng(1)
    xs = np.linspace(0.0, 15.0, 61)
    ys = np.linspace(0.0, 15.0, 47)
    persons = np.c_[rng.uniform(0, 15, (4, 2)), rng.uniform(-math.pi, math.pi, 4)]
    gx, gy = np.meshgrid(xs, ys)
    cells = np.stack([gx, gy], axis=-1)
    goal = np.array([12.0, 3.0])
    yaw_goal = np.arctan2(goal[1] - gy, goal[0] - gx)
    yaw_grid = rng.uniform(-math.pi, math.pi, gx.shape)
    for kwargs, yaws in (({"agent_yaw_rad": 0.7}, np.full(gx.shape, 0.7)), ({"face_point_xy": goal}, yaw_goal),
                         ({"agent_yaw_rad": yaw_grid}, yaw_grid)):
        expected = discomfort(cells, yaws, persons)
        assert np.allclose(comfort_field(xs, ys, persons, **kwargs), expected, rtol=1e-12, atol=1e-15)
    # spot-check a few cells against the angle-based reference
    field = comfort_field(xs, ys, persons, face_point_xy=goal)
    for j, i in ((0, 0), (10, 20), (46, 60), (23, 30)):
        ref = sum(ref_pair((xs[i], ys[j]), yaw_goal[j, i], p[:2], p[2]) for p in persons)
        assert field[j, i] == pytest.approx(ref, rel=1e-12)


def test_goal_cell_has_no_heading():
    # At the goal itself the heading is undefined; the agent's terms use cos = 0 (I_a = n_a + c*a).
    field = comfort_field([1.0], [0.0], [[0.0, 0.0, 0.0]], face_point_xy=(1.0, 0.0))
    expected = (0.438 + 0.630 + 1.430 * 0.175) * (0.856 + 1.430 * 0.285) / 10.18
    assert field[0, 0] == pytest.approx(expected, rel=1e-12)


# --- properties -------------------------------------------------------------------------------

coord = st.floats(-20, 20, allow_nan=False)
angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(ax=coord, ay=coord, ayaw=angle, px=coord, py=coord, pyaw=angle, phi=angle, tx=coord, ty=coord)
def test_invariant_under_rotating_and_translating_the_scene(ax, ay, ayaw, px, py, pyaw, phi, tx, ty):
    c, s = math.cos(phi), math.sin(phi)

    def move(x, y):
        return [c * x - s * y + tx, s * x + c * y + ty]

    before = pair_influence([ax, ay], ayaw, [px, py], pyaw)
    after = pair_influence(move(ax, ay), ayaw + phi, move(px, py), pyaw + phi)
    assert after == pytest.approx(before, rel=1e-7, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(0.01, 10), y=st.floats(-10, 10), ayaw=angle)
def test_front_at_least_behind_at_same_distance(x, y, ayaw):
    # Person at the origin facing +x; (x, y) is in front, (-x, y) its mirror image behind.
    # The agent's heading is mirrored too, so only the person's orientation term differs.
    front = pair_influence([x, y], ayaw, [0.0, 0.0], 0.0)
    behind = pair_influence([-x, y], math.pi - ayaw, [0.0, 0.0], 0.0)
    assert front >= behind - 1e-12


@settings(max_examples=50, deadline=None)
@given(px=st.floats(2, 13), py=st.floats(2, 13))
def test_grid_front_at_least_behind(px, py):
    # A scalar heading of +y is its own mirror image across the person's y axis.
    offsets = np.linspace(0.05, 2.0, 40)
    xs = np.r_[px - offsets[::-1], px + offsets]
    ys = np.linspace(py - 2.0, py + 2.0, 41)
    field = comfort_field(xs, ys, [[px, py, 0.0]], math.pi / 2)
    behind, front = field[:, :40][:, ::-1], field[:, 40:]
    assert np.all(front >= behind - 1e-12)
    assert np.any(front > behind + 1e-6)


@settings(max_examples=200, deadline=None)
@given(
    axy=st.tuples(coord, coord), ayaw=angle, pxy=st.tuples(coord, coord), pyaw=angle,
    variant=st.sampled_from(["full", "wo_hrsc", "wo_hisc", "wo_cac"]),
)
def test_normalised_influence_lies_in_unit_interval(axy, ayaw, pxy, pyaw, variant):
    value = pair_influence(axy, ayaw, pxy, pyaw, SLMParams.variant(variant))
    assert 0.0 <= value <= 1.0


@settings(max_examples=30, deadline=None)
@given(
    persons=st.lists(st.tuples(st.floats(0, 15), st.floats(0, 15), angle), min_size=1, max_size=6),
    heading=st.one_of(angle, st.tuples(st.floats(0, 15), st.floats(0, 15))),
)
def test_field_of_k_persons_is_sum_of_single_fields(persons, heading):
    xs = np.linspace(0, 15, 37)
    ys = np.linspace(0, 15, 29)
    kwargs = {"face_point_xy": heading} if isinstance(heading, tuple) else {"agent_yaw_rad": heading}
    total = comfort_field(xs, ys, persons, **kwargs)
    parts = sum(comfort_field(xs, ys, [p], **kwargs) for p in persons)
    assert np.allclose(total, parts, rtol=1e-12, atol=1e-14)
    assert np.all(np.isfinite(total)) and np.all(total >= 0) and np.all(total <= len(persons))


# --- every implementation of the formula agrees ------------------------------------------------

@pytest.mark.parametrize("variant", ["full", "wo_hrsc", "wo_hisc", "wo_cac"])
def test_all_implementations_of_the_formula_agree(variant):
    """pair_influence (numpy), point_discomfort (compiled scalar: the env's reward and the oracle's
    search, also with tabled headings) and comfort_field (compiled grid) give the same R_s, for every
    ablation variant."""
    from rlslm_ros.core.env import FastDiscomfort
    from rlslm_ros.core.slm import faced_discomfort, facing_rows, kernel_array, point_discomfort

    params = SLMParams.variant(variant)
    rng = np.random.default_rng(7)
    persons = np.c_[rng.uniform(0, 6, (5, 2)), rng.uniform(-math.pi, math.pi, 5)]
    persons[1, :2] = persons[0, :2] + 0.01  # a close pair: large, saturating values too
    xs, ys = np.linspace(0.05, 5.95, 23), np.linspace(0.05, 5.95, 17)
    yaw = 1.1
    grid = comfort_field(xs, ys, persons, agent_yaw_rad=yaw, params=params)
    fast = FastDiscomfort(persons, params)
    consts = kernel_array(params)
    assert consts.tolist() == [getattr(params, n) for n in ("m_a", "n_a", "m_p", "n_p", "a_m", "b_m", "c", "k_norm")]
    for j in range(0, len(ys), 4):
        for i in range(0, len(xs), 5):
            reference = float(discomfort(np.array([xs[i], ys[j]]), yaw, persons, params))
            compiled = point_discomfort(xs[i], ys[j], math.cos(yaw), math.sin(yaw), persons, consts)
            assert compiled == pytest.approx(reference, rel=1e-13, abs=1e-15)
            # the oracle's tabled form: the same bits, not just close
            faced = facing_rows(persons)
            assert faced_discomfort(xs[i], ys[j], math.cos(yaw), math.sin(yaw), faced, consts) == compiled
            assert fast(xs[i], ys[j], yaw) == pytest.approx(reference, rel=1e-13, abs=1e-15)
            assert grid[j, i] == pytest.approx(reference, rel=1e-12, abs=1e-15)
    assert grid.max() > 1.0  # the close pair adds up beyond one person's cap: real values compared


def test_facing_rows_tables_each_persons_heading_for_any_leading_shape():
    from rlslm_ros.core.slm import facing_rows

    track = np.zeros((2, 3, 3))
    track[..., 2] = [[0.0, math.pi / 2, math.pi], [-math.pi / 2, math.pi / 3, 0.0]]
    track[..., 0] = 7.0
    rows = facing_rows(track)
    assert rows.shape == (2, 3, 4) and np.all(rows[..., 0] == 7.0)
    assert rows[0, 1, 2:] == pytest.approx([0.0, 1.0], abs=1e-15)
    assert rows[1, 1, 2:] == pytest.approx([0.5, math.sqrt(3) / 2])
    assert facing_rows(np.zeros((0, 3))).shape == (0, 4)
