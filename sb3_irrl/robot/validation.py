"""Plausibility checks of the robot's sensor inputs (numpy only; the safety gate imports it too).

A localization glitch or a driver fault can send NaN, inf or absurd values. Every input callback (the
environment's and the safety gate's) runs its message through these checks first; a rejected message is counted,
logged and otherwise ignored: it does not refresh the input's time, so the input goes stale, the gate stops the
robot and the episode is aborted once the input's staleness limit passes (``safety.input_timeouts``).

Each check returns None for a plausible value, else the reason (a short sentence naming the value).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sb3_irrl.robot.settings import FramesConfig, RobotConfig

__all__ = ["InputLimits", "check_detections", "check_frame", "check_pose", "check_track_velocities", "check_twist"]


@dataclass(frozen=True)
class InputLimits:
    """What a plausible input is.

    :param arena: ``(xmin, xmax, ymin, ymax)`` of the map frame that poses (and map-frame detections) lie in, m
    :param max_speed: largest plausible measured planar speed, m/s
    :param max_angular: largest plausible measured yaw rate, rad/s
    :param max_range: largest plausible distance of a detection from the laser, m
    """

    arena: tuple[float, float, float, float]
    max_speed: float
    max_angular: float
    max_range: float

    @classmethod
    def from_config(cls, config: RobotConfig) -> InputLimits:
        """The limits of ``config.safety`` (the arena: ``safety.arena``, or the shuttle points grown by
        ``safety.arena_margin``)."""
        s = config.safety
        if s.arena is not None:
            xmin, xmax, ymin, ymax = (float(v) for v in s.arena)
        else:
            points = np.asarray(config.episode.shuttle_points, dtype=np.float64).reshape(-1, 2)
            (xmin, ymin), (xmax, ymax) = points.min(axis=0) - s.arena_margin, points.max(axis=0) + s.arena_margin
        return cls((xmin, xmax, ymin, ymax), s.max_measured_speed, s.max_measured_angular, s.max_detection_range)

    def inside(self, x: float, y: float) -> bool:
        """Whether the map point ``(x, y)`` lies in the arena."""
        xmin, xmax, ymin, ymax = self.arena
        return xmin <= x <= xmax and ymin <= y <= ymax


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def check_pose(pose: tuple[float, float, float], limits: InputLimits) -> str | None:
    """A map pose ``(x, y, yaw)``: finite and inside the arena."""
    if not _finite(pose):
        return f"non-finite pose {list(pose)}"
    if not limits.inside(pose[0], pose[1]):
        return f"pose ({pose[0]:.2f}, {pose[1]:.2f}) outside the arena {list(limits.arena)}"
    return None


def check_twist(twist: tuple[float, float, float], limits: InputLimits) -> str | None:
    """A measured body twist ``(vx, vy, wz)``: finite, speed and yaw rate within the plausible limits."""
    if not _finite(twist):
        return f"non-finite odometry twist {list(twist)}"
    speed = math.hypot(twist[0], twist[1])
    if speed > limits.max_speed:
        return f"odometry speed {speed:.2f} m/s above the plausible {limits.max_speed} m/s"
    if abs(twist[2]) > limits.max_angular:
        return f"odometry yaw rate {twist[2]:.2f} rad/s above the plausible {limits.max_angular} rad/s"
    return None


def check_detections(points: np.ndarray, limits: InputLimits, in_map: bool) -> str | None:
    """A frame of detections, (N, 2): every row finite and plausible (within ``max_range`` of the laser, or in the
    arena when ``in_map``). One bad row rejects the frame: the detector's output cannot be trusted then."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return None
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        return f"{int((~finite).sum())} of {len(points)} detection rows non-finite"
    if in_map:
        outside = [i for i, (x, y) in enumerate(points.tolist()) if not limits.inside(x, y)]
        if outside:
            return f"{len(outside)} of {len(points)} detections outside the arena {list(limits.arena)}"
        return None
    far = np.hypot(points[:, 0], points[:, 1]) > limits.max_range
    if far.any():
        return f"{int(far.sum())} of {len(points)} detections farther than {limits.max_range} m from the laser"
    return None


def check_track_velocities(velocities: np.ndarray, limits: InputLimits) -> str | None:
    """A tracker's velocities, (N, 2): every row finite, no person faster than ``max_speed``."""
    velocities = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(velocities).all():
        return f"non-finite track velocities in {len(velocities)} tracks"
    fast = np.hypot(velocities[:, 0], velocities[:, 1]) > limits.max_speed
    if fast.any():
        return f"{int(fast.sum())} of {len(velocities)} tracks faster than {limits.max_speed} m/s"
    return None


#: per input, the settings naming the frames its messages may be in
_FRAME_SETTINGS = {"pose": ("map",), "odom": ("odom",), "detections": ("laser", "map"), "goal": ("map",)}


def check_frame(name: str, frame_id: str, frames: FramesConfig, child_frame_id: str | None = None) -> str | None:
    """The message's ``header.frame_id`` (and odometry's ``child_frame_id``) against the configured frames.

    :param name: ``pose`` (map frame), ``odom`` (odom frame, child the base frame), ``detections`` (laser or map
        frame) or ``goal`` (map frame)
    :param frame_id: the message's ``header.frame_id``
    :param frames: the configured frames
    :param child_frame_id: odometry's ``child_frame_id``
    """
    settings = _FRAME_SETTINGS[name]
    allowed = [getattr(frames, key) for key in settings]
    if frame_id not in allowed:
        expected = " or ".join(f"{getattr(frames, key)!r} (frames.{key})" for key in settings)
        return f"{name} message in frame {frame_id!r}, expected {expected}: fix the publisher or the frames settings"
    if child_frame_id is not None and child_frame_id != frames.base:
        return f"{name} message with child_frame_id {child_frame_id!r}, expected {frames.base!r} (frames.base)"
    return None
