"""The CrowdNav test protocol (Chen, Liu, Kreiss, Alahi, "Crowd-Robot Interaction", ICRA 2019,
code: vita-epfl/CrowdNav), as scenarios.

CrowdNav tests a holonomic robot of radius 0.3 m and preferred speed 1 m/s that goes from
(0, -4) to (0, 4) through 5 humans (radius 0.3 m, preferred speed 1 m/s) that walk to their own
goals under ORCA and do not see the robot. Episodes last at most :data:`CROWDNAV_TIME_LIMIT_S`,
with a time-out once the clock reaches :data:`CROWDNAV_TIMEOUT_S` (CrowdNav checks
``global_time >= time_limit - 1`` before collision and goal). There is no map: free space.

Two rules place the humans (``crowd_sim/envs/crowd_sim.py``, ``generate_circle_crossing_human``
and ``generate_square_crossing_human``):

:func:`crowdnav_circle` ("circle crossing", the rule of the paper's Table I)
    Each human starts at angle phi ~ U[0, 2 pi) on a circle of radius 4 m, plus noise
    ``(U - 0.5) * v_pref`` on each axis, and walks to the antipode (``goal = -start``, noise
    included). A draw is rejected, and drawn again, while it is closer than
    ``r_human + r_agent + discomfort`` (0.8 m, strict ``<``) to the start or the goal of an agent
    already placed: the robot first, then the earlier humans.
:func:`crowdnav_square` ("square crossing", ``test.py --square``)
    Each human gets a side sign (-1 if U > 0.5 else +1), a start ``(U * w/2 * sign,
    (U - 0.5) * w)`` and a goal ``(U * w/2 * (-sign), (U - 0.5) * w)`` with w = 10 m; starts
    are rejected within 0.8 m of placed starts, goals within 0.8 m of placed goals. The robot is
    still (0, -4) -> (0, 4).

Seeding. Case ``i`` of a suite is drawn from ``numpy.random.RandomState(seed * 1000 + i)``,
with CrowdNav's draw order: angle, x noise, y noise (repeated on rejection); sign, start (x, y)
until accepted, goal (x, y) until accepted. CrowdNav seeds case ``i`` of its test phase with
``np.random.seed(1000 + i)`` (validation ``0 + i``, training ``2000 + i``), so ``seed=1`` uses
the test phase's seeds. We do not claim to reproduce CrowdNav's cases draw for draw (no CrowdNav
run was compared), and one rule below differs on purpose:

* square crossing also rejects a human start within 0.8 m of the *robot's goal* (CrowdNav compares
  starts with starts only). :meth:`Scenario.validate` refuses a person within
  ``person_clearance_m`` of the robot's goal, and a human standing on it at t = 0 is no test of
  navigation. Circle crossing needs no change: its rule already keeps every human start 0.8 m
  from the robot's start and goal.

Humans start at rest, facing their goal (CrowdNav sets theta = 0; a holonomic human's theta is
unused there, while the SLM reads a person's facing). The scenes carry
``CrowdParams(model="orca", robot_visible=False, preferred_speed_mps=1.0, time_step_s=0.25,
symmetry_noise=0.0)``: CrowdNav's ORCA exactly (neighbour distance 10 m, 10 neighbours, time
horizons 5 s, RVO2 radius = body + 0.01 m are CrowdParams' defaults). ``symmetry_noise`` is not
a scenario-YAML key, so a scene written with :func:`save_scenarios` reloads with the default noise:
build the suites from this module instead of from files.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from rlslm_ros.core.params import TaskParams
from rlslm_ros.core.people.motion import CrowdParams
from rlslm_ros.core.scenario import Person, Scenario

__all__ = [
    "CROWDNAV_TIME_LIMIT_S",
    "CROWDNAV_TIMEOUT_S",
    "CROWDNAV_TIME_STEP_S",
    "CROWDNAV_TEST_CASES",
    "CROWDNAV_PUBLISHED",
    "CROWDNAV_SUITES",
    "crowdnav_crowd",
    "crowdnav_circle",
    "crowdnav_square",
]

# env.config [env] time_limit (s); an episode times out once global_time >= time_limit - 1
# (crowd_sim.py step(), checked before collision and goal).
CROWDNAV_TIME_LIMIT_S = 25.0
CROWDNAV_TIMEOUT_S = CROWDNAV_TIME_LIMIT_S - 1.0
# env.config [env] time_step (s).
CROWDNAV_TIME_STEP_S = 0.25
# env.config [env] test_size: the number of test episodes.
CROWDNAV_TEST_CASES = 500
# env.config [reward] discomfort_dist (m): the gap between two bodies' edges that the placement keeps.
CROWDNAV_DISCOMFORT_M = 0.2
# env.config [sim] circle_radius (m): the humans' circle, and the robot's start and goal at (0, -/+ R).
CROWDNAV_CIRCLE_RADIUS_M = 4.0
# env.config [sim] square_width (m).
CROWDNAV_SQUARE_WIDTH_M = 10.0
# env.config [sim] human_num.
CROWDNAV_HUMANS = 5
# env.config [humans] / [robot] radius (m) and v_pref (m/s).
CROWDNAV_RADIUS_M = 0.3
CROWDNAV_V_PREF_MPS = 1.0
# Case i of a suite is seeded with seed * SEED_STRIDE + i (CrowdNav: val 0 + i, test 1000 + i, train 2000 + i).
SEED_STRIDE = 1000

# Published results, invisible robot, 5 humans, circle crossing, 500 test cases: Chen et al.,
# "Crowd-Robot Interaction: Crowd-aware Robot Navigation with Attention-based Deep Reinforcement
# Learning", ICRA 2019 (arXiv:1809.08835), Table I: success rate, collision rate, mean navigation
# time of the successful episodes (s). Transcribed from a secondary literature note, not from the
# PDF itself; one such note gives SARL as 1.00 / 0.00, the values here (0.99 / 0.01) are those
# of a second note. Check Table I before using them as a hard regression threshold.
CROWDNAV_PUBLISHED: dict[str, dict[str, float]] = {
    "ORCA": {"success": 0.43, "collision": 0.57, "time_s": 10.86},
    "CADRL": {"success": 0.78, "collision": 0.22, "time_s": 10.80},
    "LSTM-RL": {"success": 0.95, "collision": 0.03, "time_s": 11.82},
    "SARL": {"success": 0.99, "collision": 0.01, "time_s": 10.55},
    "LM-SARL": {"success": 1.00, "collision": 0.00, "time_s": 10.46},
}


def crowdnav_crowd(human_radius_m: float = CROWDNAV_RADIUS_M, v_pref_mps: float = CROWDNAV_V_PREF_MPS,
                   robot_radius_m: float = CROWDNAV_RADIUS_M) -> CrowdParams:
    """CrowdNav's humans: ORCA at 0.25 s steps, an invisible robot, no symmetry-breaking noise."""
    return CrowdParams(model="orca", robot_visible=False, preferred_speed_mps=float(v_pref_mps),
                       time_step_s=CROWDNAV_TIME_STEP_S, symmetry_noise=0.0, person_radius_m=float(human_radius_m),
                       robot_radius_m=float(robot_radius_m))


def _check(n: int, seed: int, humans: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"n must be an int >= 0, got {n!r}")
    if isinstance(humans, bool) or not isinstance(humans, int) or humans < 0:
        raise ValueError(f"humans must be an int >= 0, got {humans!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if (seed + 1) * SEED_STRIDE > 2**32:
        raise ValueError(f"seed {seed} is too large: case seeds seed * {SEED_STRIDE} + i must stay below 2**32")
    if n > SEED_STRIDE:
        raise ValueError(f"at most {SEED_STRIDE} cases per seed (case i uses seed * {SEED_STRIDE} + i), got {n}")


def _scenario(name: str, robot_start: tuple[float, float], robot_goal: tuple[float, float],
              humans: list[tuple[float, float, float, float]], crowd: CrowdParams, description: str,
              task: TaskParams) -> Scenario:
    persons = tuple(Person(float(px), float(py), math.atan2(gy - py, gx - px), 0.0, 0.0, (float(gx), float(gy)))
                    for px, py, gx, gy in humans)
    return Scenario(name=name, start=robot_start, goal=robot_goal, persons=persons, description=description,
                    crowd=crowd).validate(f"crowdnav {name}", task)


def _too_close(x: float, y: float, others: Iterable[tuple[float, float, float]], radius_m: float,
               gap_m: float) -> bool:
    """CrowdNav's placement test: whether a disc of ``radius_m`` at (x, y) (m) comes within ``gap_m``
    of any disc (x, y, radius) of ``others`` (a strict "<", as in crowd_sim.py)."""
    return any(math.hypot(x - ox, y - oy) < radius_m + r + gap_m for ox, oy, r in others)


def _cases(kind: str, n: int, seed: int, humans: int, robot_start: tuple[float, float],
           robot_goal: tuple[float, float], robot_radius_m: float, human_radius_m: float, crowd: CrowdParams,
           task: TaskParams,
           place: Callable[[np.random.RandomState, list[tuple[float, ...]]], tuple[float, float, float, float]],
           ) -> list[Scenario]:
    """``n`` cases ``crowdnav_<kind>_000..``: case i draws from ``RandomState(seed * 1000 + i)``, and
    ``place(rs, placed)`` gives each human's (x, y, goal x, goal y) given the agents placed so far,
    each (x, y, goal x, goal y, radius), the robot first."""
    out = []
    for i in range(n):
        case_seed = seed * SEED_STRIDE + i
        rs = np.random.RandomState(case_seed)
        placed: list[tuple[float, ...]] = [(*robot_start, *robot_goal, float(robot_radius_m))]
        for _ in range(humans):
            placed.append((*place(rs, placed), float(human_radius_m)))
        out.append(_scenario(f"crowdnav_{kind}_{i:03d}", robot_start, robot_goal,
                             [(px, py, gx, gy) for px, py, gx, gy, _ in placed[1:]], crowd,
                             f"CrowdNav {kind} crossing, {humans} humans, case seed {case_seed}", task))
    return out


def crowdnav_circle(n: int, seed: int = 0, humans: int = CROWDNAV_HUMANS, radius_m: float = CROWDNAV_CIRCLE_RADIUS_M,
                    human_radius_m: float = CROWDNAV_RADIUS_M, robot_radius_m: float = CROWDNAV_RADIUS_M,
                    v_pref_mps: float = CROWDNAV_V_PREF_MPS, discomfort_m: float = CROWDNAV_DISCOMFORT_M,
                    task: TaskParams = TaskParams()) -> list[Scenario]:
    """``n`` circle-crossing cases ``crowdnav_circle_000..`` (module docstring).

    :param n: number of cases (at most 1000)
    :param seed: case i is drawn from ``RandomState(seed * 1000 + i)``; 1 gives CrowdNav's test seeds
    :param humans: humans per case
    :param radius_m: the circle's radius (m); the robot goes from (0, -radius) to (0, radius)
    :param human_radius_m: a human's body radius (m)
    :param robot_radius_m: the robot's radius (m), for the placement rule
    :param v_pref_mps: the humans' preferred speed (m/s), which also scales the start noise
    :param discomfort_m: extra gap of the placement rule (m)
    :param task: for :meth:`Scenario.validate`
    """
    _check(n, seed, humans)
    robot_start, robot_goal = (0.0, -float(radius_m)), (0.0, float(radius_m))

    def place(rs: np.random.RandomState, placed: list[tuple[float, ...]]) -> tuple[float, float, float, float]:
        while True:
            angle = rs.random_sample() * math.pi * 2.0
            px_noise = (rs.random_sample() - 0.5) * v_pref_mps
            py_noise = (rs.random_sample() - 0.5) * v_pref_mps
            px = radius_m * math.cos(angle) + px_noise
            py = radius_m * math.sin(angle) + py_noise
            # clear of every placed agent's start and goal
            ends = [(ax, ay, ar) for ax, ay, _, _, ar in placed] + [(gx, gy, ar) for _, _, gx, gy, ar in placed]
            if not _too_close(px, py, ends, human_radius_m, discomfort_m):
                return px, py, -px, -py

    return _cases("circle", n, seed, humans, robot_start, robot_goal, robot_radius_m, human_radius_m,
                  crowdnav_crowd(human_radius_m, v_pref_mps, robot_radius_m), task, place)


def crowdnav_square(n: int, seed: int = 0, humans: int = CROWDNAV_HUMANS, width_m: float = CROWDNAV_SQUARE_WIDTH_M,
                    robot_circle_radius_m: float = CROWDNAV_CIRCLE_RADIUS_M,
                    human_radius_m: float = CROWDNAV_RADIUS_M, robot_radius_m: float = CROWDNAV_RADIUS_M,
                    v_pref_mps: float = CROWDNAV_V_PREF_MPS, discomfort_m: float = CROWDNAV_DISCOMFORT_M,
                    task: TaskParams = TaskParams()) -> list[Scenario]:
    """``n`` square-crossing cases ``crowdnav_square_000..`` (module docstring).

    :param n: number of cases (at most 1000)
    :param seed: case i is drawn from ``RandomState(seed * 1000 + i)``
    :param humans: humans per case
    :param width_m: the square's side (m); starts and goals lie in [-w/2, w/2) x [-w/2, w/2)
    :param robot_circle_radius_m: the robot goes from (0, -r) to (0, r) (CrowdNav's circle_radius)
    :param human_radius_m: a human's body radius (m)
    :param robot_radius_m: the robot's radius (m), for the placement rule
    :param v_pref_mps: the humans' preferred speed (m/s)
    :param discomfort_m: extra gap of the placement rule (m)
    :param task: for :meth:`Scenario.validate`
    """
    _check(n, seed, humans)
    robot_start, robot_goal = (0.0, -float(robot_circle_radius_m)), (0.0, float(robot_circle_radius_m))

    def place(rs: np.random.RandomState, placed: list[tuple[float, ...]]) -> tuple[float, float, float, float]:
        sign = -1.0 if rs.random_sample() > 0.5 else 1.0
        # not in CrowdNav: keep the robot's goal free (module docstring)
        starts = [(ax, ay, ar) for ax, ay, _, _, ar in placed] + [(*robot_goal, float(robot_radius_m))]
        while True:
            px = rs.random_sample() * width_m * 0.5 * sign
            py = (rs.random_sample() - 0.5) * width_m
            if not _too_close(px, py, starts, human_radius_m, discomfort_m):
                break
        goals = [(gx, gy, ar) for _, _, gx, gy, ar in placed]
        while True:
            gx = rs.random_sample() * width_m * 0.5 * -sign
            gy = (rs.random_sample() - 0.5) * width_m
            if not _too_close(gx, gy, goals, human_radius_m, discomfort_m):
                return px, py, gx, gy

    return _cases("square", n, seed, humans, robot_start, robot_goal, robot_radius_m, human_radius_m,
                  crowdnav_crowd(human_radius_m, v_pref_mps, robot_radius_m), task, place)


CROWDNAV_SUITES: dict[str, Callable[..., list[Scenario]]] = {
    "circle_crossing": crowdnav_circle,
    "square_crossing": crowdnav_square,
}
