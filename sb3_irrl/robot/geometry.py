"""Planar geometry (numpy only; imported by the light-weight safety gate too)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["laser_to_map", "quaternion_from_yaw", "rotation", "wrap_angle", "yaw_from_quaternion"]


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a quaternion, radians."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rotation(yaw: float) -> np.ndarray:
    """2x2 rotation matrix by ``yaw`` (body -> map when ``yaw`` is the body's heading)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def laser_to_map(
    points: np.ndarray, robot_pose: tuple[float, float, float], laser_offset: tuple[float, float, float]
) -> np.ndarray:
    """Points in the laser frame -> map frame, through the laser's fixed offset on the robot and the robot's pose.

    :param points: (N, 2) in the laser frame
    :param robot_pose: ``(x, y, yaw)`` of the base in the map frame
    :param laser_offset: ``(x, y, yaw)`` of the laser in the base frame
    :return: (N, 2) in the map frame
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ox, oy, oyaw = laser_offset
    in_base = points @ rotation(oyaw).T + np.array([ox, oy])
    x, y, yaw = robot_pose
    return in_base @ rotation(yaw).T + np.array([x, y])
