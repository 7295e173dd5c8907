"""The paper's constants, in one place.

:class:`SLMParams` holds the fitted Social Locomotion Model constants (Zhou et al. 2022, as
printed in the RLSLM paper) and :class:`TaskParams` the navigation task's constants (step
length, headings, reward weights). Everything else reads them from here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

Component = Literal["hrsc", "hisc", "cac"]
# The order of SLMParams.kernel_constants(): compiled kernels take the constants as one array.
KERNEL_CONSTANT_NAMES = ("m_a", "n_a", "m_p", "n_p", "a_m", "b_m", "c", "k_norm")


# The comfort weight sigma. The paper's nominal value (its per-scenario A2C runs, its presets and
# tables) and the default of everything a user runs: on scenes rated by the paper's study, the
# generalist matches the rated paths' comfort at sigma 2, and falls clearly below it at 0.5,
# because it follows the reward's optimum more closely than the paper's A2C did (docs/design.md
# section 3).
PAPER_SIGMA = 0.5
DEFAULT_SIGMA = 2.0


def check_settings(settings: object, numbers: tuple[str, ...], integers: tuple[str, ...],
                   zero_allowed: bool = True) -> None:
    """Refuse, naming the class and the field, a setting in ``numbers`` that is not a finite number
    >= 0 (> 0 without ``zero_allowed``), or one in ``integers`` that is not an integer >= 1.

    :raises ValueError: with a one-line reason
    """
    kind = type(settings).__name__
    for name in numbers:
        value = getattr(settings, name)
        if not (math.isfinite(value) and (value >= 0 if zero_allowed else value > 0)):
            bound = ">= 0" if zero_allowed else "> 0"
            raise ValueError(f"{kind}.{name} must be a finite number {bound}, got {value!r}")
    for name in integers:
        value = getattr(settings, name)
        if int(value) != value or value < 1:
            raise ValueError(f"{kind}.{name} must be an integer >= 1, got {value!r}")


@dataclass(frozen=True)
class SLMParams:
    """Constants of the Social Locomotion Model comfort field (docs/design.md section 2).

    :param m_a: agent heading-relevant social component (HRSC) weight
    :param n_a: agent heading-irrelevant social component (HISC) constant
    :param m_p: person HRSC weight
    :param n_p: person HISC constant
    :param a_m: body ellipse semi-axis across the shoulders (m)
    :param b_m: body ellipse semi-axis front to back (m)
    :param c: weight of the collision-avoidance component (CAC)
    :param k_norm: normalisation upper limit K; F' = min(F / K, 1)
    """

    m_a: float = 0.321
    n_a: float = 0.856
    m_p: float = 0.438
    n_p: float = 0.630
    a_m: float = 0.285
    b_m: float = 0.175
    c: float = 1.430
    k_norm: float = 10.180

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"SLMParams.{field.name} must be a finite number, got {value!r}")
            if value < 0:
                raise ValueError(f"SLMParams.{field.name} must be >= 0, got {value!r}")
        if self.a_m <= 0 or self.b_m <= 0:
            raise ValueError("SLMParams body ellipse semi-axes a_m and b_m must be > 0")
        if self.k_norm <= 0:
            raise ValueError("SLMParams.k_norm must be > 0")

    def without(self, component: Component) -> SLMParams:
        """Return a copy with one component removed, for the paper's ablations.

        :param component: ``"hrsc"`` (m_a = m_p = 0), ``"hisc"`` (n_a = n_p = 0) or
            ``"cac"`` (c = 0)
        """
        key = component.lower()
        if key == "hrsc":
            return dataclasses.replace(self, m_a=0.0, m_p=0.0)
        if key == "hisc":
            return dataclasses.replace(self, n_a=0.0, n_p=0.0)
        if key == "cac":
            return dataclasses.replace(self, c=0.0)
        raise ValueError(f"unknown SLM component {component!r}; expected 'hrsc', 'hisc' or 'cac'")

    @classmethod
    def variant(cls, name: str) -> SLMParams:
        """Parse a variant name: ``"full"`` or ``"wo_hrsc"`` / ``"wo_hisc"`` / ``"wo_cac"``."""
        key = name.lower().replace("-", "_").replace("/", "_")
        if key == "full":
            return cls()
        for prefix in ("wo_", "without_", "w_o_"):
            if key.startswith(prefix):
                return cls().without(key[len(prefix):])  # type: ignore[arg-type]
        raise ValueError(f"unknown SLM variant {name!r}; expected full, wo_hrsc, wo_hisc or wo_cac")

    def variant_name(self) -> str | None:
        """The name :meth:`variant` gives these constants (``full``, ``wo_hrsc``, ...), or None."""
        for name in ("full", "wo_hrsc", "wo_hisc", "wo_cac"):
            if SLMParams.variant(name) == self:
                return name
        return None

    def kernel_constants(self) -> tuple[float, float, float, float, float, float, float, float]:
        """The constants in the one order every implementation of the formula unpacks them:
        ``(m_a, n_a, m_p, n_p, a_m, b_m, c, k_norm)`` (:data:`KERNEL_CONSTANT_NAMES`)."""
        return tuple(float(getattr(self, name)) for name in KERNEL_CONSTANT_NAMES)  # type: ignore[return-value]


@dataclass(frozen=True)
class TaskParams:
    """Constants of the navigation task (docs/design.md sections 1, 3 and 4).

    :param step_length_m: distance moved per step, l (m)
    :param n_headings: number of discrete headings; action k means yaw 2*pi*k/n
    :param alpha: energy cost per step
    :param sigma: weight of the social discomfort term of the paper's task (:data:`PAPER_SIGMA`;
        the nodes and CLIs default to :data:`DEFAULT_SIGMA`)
    :param terminal_reward: C, +C at the goal and -C on failure
    :param max_steps: step limit of an episode
    :param gamma: discount factor (paper appendix and the authors' code)
    :param person_clearance_m: no person may stand this close to the start or goal (m)
    :param smoothing_sigma_samples: Gaussian smoothing width of a path, in samples
    :param robot_radius_m: the robot is a disc of this radius for collisions with the map and
        with persons (m); for the SLM, persons keep their body ellipse
    :param person_radius_m: a person's disc for collisions with the robot (m)
    :param robot_speed_mps: the robot's speed along a step (m/s): one step takes
        ``step_length_m / robot_speed_mps`` seconds, and a stay as long
    """

    step_length_m: float = 0.45
    n_headings: int = 20
    alpha: float = 1.0
    sigma: float = PAPER_SIGMA
    terminal_reward: float = 500.0
    max_steps: int = 1000
    gamma: float = 0.8
    person_clearance_m: float = 0.3
    smoothing_sigma_samples: float = 2.0
    robot_radius_m: float = 0.3
    person_radius_m: float = 0.3
    robot_speed_mps: float = 1.0

    @property
    def step_time_s(self) -> float:
        """How long one step takes (s)."""
        return self.step_length_m / self.robot_speed_mps

    @property
    def collision_distance_m(self) -> float:
        """Robot and person touch below this centre distance (m)."""
        return self.robot_radius_m + self.person_radius_m

    def heading_yaw_rad(self, action: int) -> float:
        """Yaw (rad, CCW from +x) of discrete action ``action``."""
        return 2.0 * math.pi * int(action) / self.n_headings
