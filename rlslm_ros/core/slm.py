"""The Social Locomotion Model (SLM) comfort field (paper, "Social Influence"; docs/design.md section 2).

For the agent A and each person P::

    F   = I_agent * I_person / d^2          d = |A - P| (m)
    F'  = min(F / K, 1)                     normalised and capped discomfort in [0, 1]
    I   = m * max(cos(theta_h), 0) + n + c * I_CA
    I_CA = a*b / sqrt(a^2 cos^2(theta) + b^2 sin^2(theta))

Each body (person and agent) uses its own heading: ``theta_h`` and ``theta`` are both the angle
between that body's facing direction and the direction from it to the other body. So I_CA is
the body-ellipse radius toward the other body: b front and back, a at the shoulders. Since
``a^2 cos^2 + b^2 sin^2 = b^2 + (a^2 - b^2) cos^2``, no trigonometry is needed beyond the
headings' unit vectors, which keeps the grid kernel cheap.

Three implementations of the formula serve three access patterns, and all read the constants
from :meth:`SLMParams.kernel_constants`, in one order:

- :func:`pair_influence`, the broadcasting numpy form (the reference; features and metrics);
- :func:`point_discomfort`, a compiled scalar R_s at one agent pose (the environment's reward,
  where a numpy call per step would cost more than the formula), and :func:`faced_discomfort`,
  the same against persons whose headings' cosines and sines are tabled once (the oracle's search);
- :func:`comfort_field`, the summed field on a grid, a compiled kernel that fuses the whole
  formula into one pass per person (costmaps and figures).

``test_slm.py`` asserts that the three agree.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from rlslm_ros.core.params import SLMParams

__all__ = ["SLMParams", "pair_influence", "discomfort", "point_discomfort", "faced_discomfort", "facing_rows",
           "comfort_field", "as_persons_array", "kernel_array", "COINCIDENT_DISTANCE_M"]

# Below this separation (m) the two bodies coincide: the direction between them is undefined
# and F' is taken as saturated (1), the limit of d -> 0.
COINCIDENT_DISTANCE_M = 1e-9
_COINCIDENT_D2 = COINCIDENT_DISTANCE_M**2


def _require_finite(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def as_persons_array(persons: Any) -> np.ndarray:
    """Validate persons as a float array of shape (k, 3): x (m), y (m), yaw (rad).

    :param persons: array-like of shape (k, 2) or (k, 3); a missing yaw means yaw = 0
    :return: array of shape (k, 3); k may be 0
    """
    arr = np.asarray(persons, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise ValueError(f"persons must have shape (k, 2) or (k, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("persons must be finite (no NaN or inf)")
    if arr.shape[1] == 2:
        arr = np.concatenate([arr, np.zeros((arr.shape[0], 1))], axis=1)
    return arr


def kernel_array(params: SLMParams) -> np.ndarray:
    """:meth:`SLMParams.kernel_constants` as the float64 array the compiled kernels take."""
    return np.array(params.kernel_constants(), dtype=np.float64)


def _body_influence(cos_h: np.ndarray, m: float, n: float, a: float, b: float, c: float) -> np.ndarray:
    """I_human for a body whose facing makes cos(theta_h) = ``cos_h`` with the other body."""
    i_ca = a * b / np.sqrt(b * b + (a * a - b * b) * cos_h * cos_h)
    return m * np.maximum(cos_h, 0.0) + n + c * i_ca


def pair_influence(
    agent_xy: Any,
    agent_yaw: Any,
    person_xy: Any,
    person_yaw: Any,
    params: SLMParams = SLMParams(),
) -> np.ndarray:
    """Normalised, capped discomfort F' that an agent causes one person.

    All inputs broadcast against each other as numpy arrays.

    :param agent_xy: agent position (m), shape (..., 2)
    :param agent_yaw: agent heading (rad, CCW from +x), shape (...)
    :param person_xy: person position (m), shape (..., 2)
    :param person_yaw: person facing (rad, CCW from +x), shape (...)
    :param params: SLM constants
    :return: F' in [0, 1], with the broadcast shape of the inputs (without the xy axis)
    :raises ValueError: on non-finite input or a last axis that is not of size 2
    """
    axy = _require_finite("agent_xy", agent_xy)
    pxy = _require_finite("person_xy", person_xy)
    ayaw = _require_finite("agent_yaw", agent_yaw)
    pyaw = _require_finite("person_yaw", person_yaw)
    if axy.shape[-1:] != (2,) or pxy.shape[-1:] != (2,):
        raise ValueError("agent_xy and person_xy must have a last axis of size 2")
    dx = axy[..., 0] - pxy[..., 0]  # person -> agent
    dy = axy[..., 1] - pxy[..., 1]
    d2 = dx * dx + dy * dy
    coincident = d2 < _COINCIDENT_D2
    d2_safe = np.where(coincident, 1.0, d2)
    inv_d = 1.0 / np.sqrt(d2_safe)
    # Person: angle between its facing and the direction person -> agent.
    cos_p = (np.cos(pyaw) * dx + np.sin(pyaw) * dy) * inv_d
    # Agent: angle between its heading and the direction agent -> person.
    cos_a = -(np.cos(ayaw) * dx + np.sin(ayaw) * dy) * inv_d
    cos_p = np.where(coincident, 0.0, cos_p)
    cos_a = np.where(coincident, 0.0, cos_a)
    m_a, n_a, m_p, n_p, a, b, c, k_norm = params.kernel_constants()
    i_person = _body_influence(cos_p, m_p, n_p, a, b, c)
    i_agent = _body_influence(cos_a, m_a, n_a, a, b, c)
    f_norm = i_agent * i_person / d2_safe / k_norm
    return np.where(coincident, 1.0, np.minimum(f_norm, 1.0))


def discomfort(agent_xy: Any, agent_yaw: Any, persons: Any, params: SLMParams = SLMParams()) -> np.ndarray:
    """R_s: the sum over persons of F' at one or many agent poses.

    :param agent_xy: agent position(s) (m), shape (..., 2)
    :param agent_yaw: agent heading(s) (rad), shape (...)
    :param persons: shape (k, 2 or 3) as x (m), y (m), yaw (rad)
    :param params: SLM constants
    :return: summed F' with shape (...); zero persons give zeros
    """
    ppl = as_persons_array(persons)
    axy = _require_finite("agent_xy", agent_xy)
    ayaw = _require_finite("agent_yaw", agent_yaw)
    out_shape = np.broadcast_shapes(axy.shape[:-1], ayaw.shape)
    if ppl.shape[0] == 0:
        return np.zeros(out_shape)
    per_person = pair_influence(axy[..., None, :], ayaw[..., None], ppl[:, :2], ppl[:, 2], params)
    return per_person.sum(axis=-1)


@njit(cache=True, inline="always")
def _pair_discomfort(dx: float, dy: float, cos_p: float, sin_p: float, hx: float, hy: float,
                     consts: np.ndarray) -> float:
    """F' of one person whose facing is (cos_p, sin_p), the agent at (dx, dy) from them with heading (hx, hy)."""
    m_a, n_a, m_p, n_p, a, b, c, k_norm = consts
    d2 = dx * dx + dy * dy
    if d2 < _COINCIDENT_D2:
        return 1.0
    inv_d = 1.0 / math.sqrt(d2)
    cp = (cos_p * dx + sin_p * dy) * inv_d
    ca = -(hx * dx + hy * dy) * inv_d
    ip = m_p * max(cp, 0.0) + n_p + c * a * b / math.sqrt(b * b + (a * a - b * b) * cp * cp)
    ia = m_a * max(ca, 0.0) + n_a + c * a * b / math.sqrt(b * b + (a * a - b * b) * ca * ca)
    return min(ia * ip / d2 / k_norm, 1.0)


@njit(cache=True)
def point_discomfort(x: float, y: float, hx: float, hy: float, persons: np.ndarray, consts: np.ndarray) -> float:
    """R_s at the agent position (x, y) (m) with heading unit vector (hx, hy), compiled.

    Exact IEEE arithmetic in the order of :func:`pair_influence` (no fast-math), so the
    environment's reward and the oracle's search agree with it to rounding.

    :param x: agent x (m)
    :param y: agent y (m)
    :param hx: cos of the agent heading
    :param hy: sin of the agent heading
    :param persons: shape (k, 3): x (m), y (m), yaw (rad); finite
    :param consts: :func:`kernel_array` of the SLM constants
    """
    total = 0.0
    for k in range(persons.shape[0]):
        total += _pair_discomfort(x - persons[k, 0], y - persons[k, 1], math.cos(persons[k, 2]),
                                  math.sin(persons[k, 2]), hx, hy, consts)
    return total


@njit(cache=True)
def _facing_flat(flat: np.ndarray) -> np.ndarray:
    out = np.empty((flat.shape[0], 4))
    for k in range(flat.shape[0]):
        out[k, 0] = flat[k, 0]
        out[k, 1] = flat[k, 1]
        out[k, 2] = math.cos(flat[k, 2])
        out[k, 3] = math.sin(flat[k, 2])
    return out


def facing_rows(persons: Any) -> np.ndarray:
    """Persons of shape (..., k, 3) as (..., k, 4): x (m), y (m), cos yaw, sin yaw, for :func:`faced_discomfort`.

    A search that evaluates R_s many times against the same persons pays their trigonometry once
    (the compiled ``math.cos``/``math.sin`` of :func:`point_discomfort`, so the bits agree).
    """
    arr = np.ascontiguousarray(persons, dtype=np.float64)
    return _facing_flat(arr.reshape(-1, arr.shape[-1])).reshape(arr.shape[:-1] + (4,))


@njit(cache=True)
def faced_discomfort(x: float, y: float, hx: float, hy: float, faced: np.ndarray, consts: np.ndarray) -> float:
    """:func:`point_discomfort` against :func:`facing_rows` of the persons: the same bits, faster.

    :param faced: shape (k, 4): x (m), y (m), cos yaw, sin yaw
    """
    total = 0.0
    for k in range(faced.shape[0]):
        total += _pair_discomfort(x - faced[k, 0], y - faced[k, 1], faced[k, 2], faced[k, 3], hx, hy, consts)
    return total


@njit(cache=True, error_model="numpy", fastmath={"afn", "arcp", "contract"}, inline="always")
def _rsqrt(x: float) -> float:
    """1/sqrt(x), relative error below 1e-14: a float32 estimate and one float64 Newton step.

    The float64 divide and square root units bound this kernel; the estimate avoids both.
    """
    y = np.float64(np.float32(1.0) / math.sqrt(np.float32(x)))
    return y * (1.5 - 0.5 * x * y * y)


@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _field_kernel(
    xs: np.ndarray,
    ys: np.ndarray,
    persons: np.ndarray,
    mode: int,
    yaw_scalar: float,
    goal_x: float,
    goal_y: float,
    yaw_grid: np.ndarray,
    consts: np.ndarray,
    out: np.ndarray,
) -> None:
    """Accumulate summed F' into ``out`` (ny, nx); mode 0 scalar yaw, 1 face goal, 2 yaw grid."""
    m_a, n_a, m_p, n_p, a, b, c, k_norm = consts
    cab = c * a * b
    b2 = b * b
    dab = a * a - b * b
    inv_k = 1.0 / k_norm
    nx = xs.shape[0]
    ny = ys.shape[0]
    hx = np.empty(nx)
    hy = np.empty(nx)
    n_persons = persons.shape[0]
    p_fx = np.cos(persons[:, 2])
    p_fy = np.sin(persons[:, 2])
    for j in range(ny):
        y = ys[j]
        # The agent's heading unit vector for every cell of this row.
        if mode == 0:
            for i in range(nx):
                hx[i] = np.cos(yaw_scalar)
                hy[i] = np.sin(yaw_scalar)
        elif mode == 1:
            for i in range(nx):
                gx = goal_x - xs[i]
                gy = goal_y - y
                g2 = gx * gx + gy * gy
                # At the goal itself the heading is undefined: a zero vector (cos = 0).
                inv_g = 1.0 / math.sqrt(g2) if g2 > 0.0 else 0.0
                hx[i] = gx * inv_g
                hy[i] = gy * inv_g
        else:
            for i in range(nx):
                hx[i] = np.cos(yaw_grid[j, i])
                hy[i] = np.sin(yaw_grid[j, i])
        for k in range(n_persons):
            px = persons[k, 0]
            py = persons[k, 1]
            fx = p_fx[k]
            fy = p_fy[k]
            dy = y - py
            for i in range(nx):
                dx = xs[i] - px
                d2 = dx * dx + dy * dy
                coincident = d2 < _COINCIDENT_D2
                d2s = 1.0 if coincident else d2
                inv_d = _rsqrt(d2s)
                cp = (fx * dx + fy * dy) * inv_d
                ca = -(hx[i] * dx + hy[i] * dy) * inv_d
                # Ternaries rather than max()/min() keep this loop branch-free so it vectorises.
                ip = m_p * (cp if cp > 0.0 else 0.0) + n_p + cab * _rsqrt(b2 + dab * cp * cp)
                ia = m_a * (ca if ca > 0.0 else 0.0) + n_a + cab * _rsqrt(b2 + dab * ca * ca)
                f = ia * ip * (inv_d * inv_d) * inv_k
                f = f if f < 1.0 else 1.0
                out[j, i] += 1.0 if coincident else f


def comfort_field(
    xs: Any,
    ys: Any,
    persons: Any,
    agent_yaw_rad: Any = 0.0,
    face_point_xy: Any = None,
    params: SLMParams = SLMParams(),
) -> np.ndarray:
    """Summed F' of all persons on a grid of hypothetical agent positions.

    The agent's heading at each cell is either given (``agent_yaw_rad``) or points from the
    cell toward one point (``face_point_xy``, usually the goal: docs/design.md section 2's
    costmap default).

    :param xs: cell x coordinates (m), shape (nx,)
    :param ys: cell y coordinates (m), shape (ny,)
    :param persons: shape (k, 2 or 3) as x (m), y (m), yaw (rad); k may be 0
    :param agent_yaw_rad: the agent heading (rad): one yaw for every cell, or a grid of shape
        (ny, nx); ignored when ``face_point_xy`` is given
    :param face_point_xy: a point (x, y) (m) that every cell faces; the point's own cell has no
        heading, so its heading terms use cos = 0
    :param params: SLM constants
    :return: field of shape (ny, nx), finite, each person contributing at most 1
    :raises ValueError: on non-finite input or inconsistent shapes
    """
    xs_a = _require_finite("xs", xs).reshape(-1)
    ys_a = _require_finite("ys", ys).reshape(-1)
    ppl = as_persons_array(persons)
    out = np.zeros((ys_a.shape[0], xs_a.shape[0]))
    yaw_grid = np.zeros((1, 1))
    yaw_scalar = goal_x = goal_y = 0.0
    if face_point_xy is not None:
        point = _require_finite("face_point_xy", face_point_xy)
        if point.shape != (2,):
            raise ValueError(f"face_point_xy must be a point (x, y), got shape {point.shape}")
        mode, goal_x, goal_y = 1, float(point[0]), float(point[1])
    else:
        yaw = _require_finite("agent_yaw_rad", agent_yaw_rad)
        if yaw.ndim == 0:
            mode, yaw_scalar = 0, float(yaw)
        elif yaw.shape == out.shape:
            mode, yaw_grid = 2, np.ascontiguousarray(yaw)
        else:
            raise ValueError(
                f"agent_yaw_rad must be a scalar or a yaw grid of shape {out.shape} (len(ys), len(xs)); "
                f"got shape {yaw.shape} (a point to face goes in face_point_xy)"
            )
    if ppl.shape[0] == 0 or out.size == 0:
        return out
    _field_kernel(xs_a, ys_a, np.ascontiguousarray(ppl), mode, yaw_scalar, goal_x, goal_y, yaw_grid,
                  kernel_array(params), out)
    return out
