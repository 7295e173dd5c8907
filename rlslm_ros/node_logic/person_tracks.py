"""The nodes' side of person tracking: detection frames in, tracked persons out (ROS-free).

``persons`` carries anonymous detections (a PoseArray, as DR-SPAAM or a leg detector publishes
them). :class:`PersonTracks` feeds each accepted frame to a
:class:`~rlslm_ros.core.people.tracking.PersonTracker` and gives the nodes the tracks as the
environment's moving persons, ``(n, 5)`` x, y, yaw, vx, vy, predicted to the moment they are
asked for. What it adds to the tracker:

- **Time.** A frame's time is its header stamp; a frame with an unset stamp (0) takes its
  monotonic receive time instead. The tracks are asked for at a receive time, which is carried
  over into the stamps' time base (the last frame's stamp plus the receive time since it).
  A stamp more than ``backward_tolerance_s`` before the last one (a bag loop, a simulator reset,
  a clock stepped back), or a switch between set and unset stamps, restarts the tracks with a
  warning: the tracker itself never resets (it skips a frame that goes back, with its own
  warning, which is what a smaller step back gets).
- **Orientation.** ``detection_yaw`` says which detections carry a real orientation: ``pose``
  (all: the tracks take it), ``velocity`` (none: a track faces its velocity when moving faster
  than ``yaw_from_velocity_min_mps``, else keeps its yaw) or ``auto`` (all but those whose
  quaternion is exactly the identity, which detectors without orientation leave in place).
- **Warm-up.** Tracks need ``confirm_hits`` frames to be confirmed. Until that many frames have
  arrived since the start, a restart, or a gap in the frames longer than ``max_coast_s`` (every
  track lost), :attr:`PersonTracks.ready` is False while a tentative track exists, so that a
  node does not take "no confirmed track yet" for "nobody there".

Only confirmed tracks are returned; a track that misses detections coasts on its constant
velocity for up to ``max_coast_s``, so a person who is not detected for a moment stays.

- **Standing.** A detector's noise gives a standing person's track a small speed of its own
  (about 0.06 m/s at a median with 5 cm of noise per detection at 10 Hz, 0.13 m/s with 10 cm).
  :meth:`PersonTracks.persons_at` reports a track slower than ``standing_max_mps`` as standing
  (velocity zero), so that the policies treat a standing person as standing; the tracks
  themselves (:meth:`PersonTracks.tracks_at`, the markers) keep their estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rlslm_ros.core.people.tracking import PersonTracker, TrackedPersons, TrackerParams
from rlslm_ros.node_logic.stamp_monitor import DEFAULT_BACKWARD_TOLERANCE_S, NS_PER_S

__all__ = ["DEFAULT_STANDING_MAX_MPS", "DETECTION_YAW_MODES", "PersonTracks", "yaw_given"]

DETECTION_YAW_MODES = ("pose", "velocity", "auto")
# Tracks slower than this (m/s) are passed on as standing: above the speed that 5 cm of
# detection noise gives a standing person's track at 10 Hz in 9 frames of 10.
DEFAULT_STANDING_MAX_MPS = 0.15


def yaw_given(mode: str, identity_orientation: np.ndarray) -> np.ndarray:
    """Which detections carry a real orientation under ``mode`` (:data:`DETECTION_YAW_MODES`).

    :param mode: ``pose``, ``velocity`` or ``auto``
    :param identity_orientation: shape (k,): the detection's quaternion is exactly (0, 0, 0, 1)
    """
    unset = np.asarray(identity_orientation, dtype=bool).reshape(-1)
    if mode == "pose":
        return np.ones(unset.shape, dtype=bool)
    if mode == "velocity":
        return np.zeros(unset.shape, dtype=bool)
    if mode == "auto":
        return ~unset
    raise ValueError(f"detection_yaw must be one of {', '.join(DETECTION_YAW_MODES)}, got {mode!r}")


@dataclass
class PersonTracks:
    """Tracks of the ``persons`` detections; see the module docstring.

    :param params: the tracker's constants
    :param detection_yaw: one of :data:`DETECTION_YAW_MODES`
    :param backward_tolerance_s: a stamp further back than this restarts the tracks (s)
    :param standing_max_mps: :meth:`persons_at` reports a slower track as standing (m/s); 0: never
    """

    params: TrackerParams = field(default_factory=TrackerParams)
    detection_yaw: str = "auto"
    backward_tolerance_s: float = DEFAULT_BACKWARD_TOLERANCE_S
    standing_max_mps: float = DEFAULT_STANDING_MAX_MPS
    frames: int = 0
    restarts: int = 0
    _tracker: PersonTracker = field(init=False, repr=False)
    _last_t_s: float | None = field(default=None, init=False, repr=False)
    _last_received_s: float = field(default=0.0, init=False, repr=False)
    _stamped: bool | None = field(default=None, init=False, repr=False)
    _run_frames: int = field(default=0, init=False, repr=False)
    _tentative: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        yaw_given(self.detection_yaw, np.zeros(0, dtype=bool))  # refuses an unknown mode
        _check_standing(self.standing_max_mps)
        self._tracker = PersonTracker(self.params)

    def reconfigure(self, params: TrackerParams, detection_yaw: str,
                    standing_max_mps: float | None = None) -> None:
        """New constants: the tracks restart (ids go on, never reused).

        :param standing_max_mps: a new ``standing_max_mps``; None keeps it
        """
        yaw_given(detection_yaw, np.zeros(0, dtype=bool))
        if standing_max_mps is not None:
            self.standing_max_mps = _check_standing(standing_max_mps)
        self.params, self.detection_yaw = params, detection_yaw
        self._tracker.params = params
        self.reset()

    def reset(self) -> None:
        """Forget every track and the time base."""
        self._tracker.reset()
        self._last_t_s, self._stamped, self._run_frames, self._tentative = None, None, 0, 0

    @property
    def ready(self) -> bool:
        """A frame arrived, and every person detected since the tracks (re)started had enough
        frames to be confirmed (or there is no tentative track)."""
        return self._last_t_s is not None and (self._run_frames >= self.params.confirm_hits or self._tentative == 0)

    @property
    def has_frames(self) -> bool:
        """At least one frame since the tracks (re)started."""
        return self._last_t_s is not None

    def update(self, detections: np.ndarray, identity_orientation: np.ndarray, stamp_ns: int,
               received_s: float) -> list[str]:
        """Track one accepted frame of detections; return the warnings (one line each).

        :param detections: shape (k, 3): x (m), y (m), yaw (rad), finite
        :param identity_orientation: shape (k,): the detection's quaternion was exactly the identity
        :param stamp_ns: the frame's header stamp (ns); 0 when unset
        :param received_s: when it arrived (monotonic s)
        """
        warnings: list[str] = []
        stamped = int(stamp_ns) != 0
        t_s = int(stamp_ns) / NS_PER_S if stamped else float(received_s)
        if self._stamped is not None and stamped != self._stamped:
            warnings.append("persons stamps switched between set and unset: tracks restarted")
            self._restart()
        elif self._last_t_s is not None and t_s < self._last_t_s - self.backward_tolerance_s:
            warnings.append(f"persons stamp went back {self._last_t_s - t_s:.3f} s: tracks restarted")
            self._restart()
        gap = None if self._last_t_s is None else t_s - self._last_t_s
        report = self._tracker.update(t_s, np.asarray(detections, dtype=np.float64).reshape(-1, 3),
                                      yaw_given(self.detection_yaw, identity_orientation))
        warnings.extend(report.warnings)
        self.frames += 1
        if report.skipped:
            return warnings
        self._run_frames = 1 if gap is not None and gap > self.params.max_coast_s else self._run_frames + 1
        self._last_t_s, self._last_received_s, self._stamped = t_s, float(received_s), stamped
        self._tentative = report.tracks - report.confirmed
        return warnings

    def _restart(self) -> None:
        self.restarts += 1
        self.reset()

    def time_at(self, received_s: float) -> float | None:
        """The tracks' time (s, in the stamps' base) at monotonic ``received_s``; None before any frame."""
        if self._last_t_s is None:
            return None
        return self._last_t_s + max(0.0, float(received_s) - self._last_received_s)

    def tracks_at(self, received_s: float) -> TrackedPersons:
        """The confirmed tracks predicted to monotonic ``received_s`` (none before any frame)."""
        t = self.time_at(received_s)
        if t is None or not math.isfinite(t):
            return self._tracker.persons(None)
        return self._tracker.persons(t)

    def persons_at(self, received_s: float) -> np.ndarray:
        """The confirmed tracks at monotonic ``received_s`` as shape (n, 5): x, y, yaw, vx, vy;
        a track slower than ``standing_max_mps`` stands (vx = vy = 0)."""
        persons = self.tracks_at(received_s).as_array()
        standing = np.hypot(persons[:, 3], persons[:, 4]) < self.standing_max_mps
        persons[standing, 3:5] = 0.0
        return persons


def _check_standing(value: float) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"standing_max_mps must be a finite number >= 0, got {value!r}")
    return float(value)
