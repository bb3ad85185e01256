"""A simulated robot: a ROS 2 node that plays the robot side over the same topics as the real stack.

* subscribes ``/cmd_vel`` (Twist or TwistStamped, as configured) and integrates a holonomic (Mecanum) base, or a
  differential one (``drive.kinematics``: the sideways command is dropped):
  body-frame ``vx, vy, wz`` approach the command under the base's acceleration limits at ``physics_hz``;
  an optional own command timeout (``sim_robot.cmd_timeout``, off by default so tests see what the gate does);
* publishes ``/odom`` (nav_msgs/Odometry, odom frame = map frame at start, twist in the body frame),
  ``/mcl_pose`` (PoseWithCovarianceStamped, map frame, yaw variance at covariance[35], x/y at [0]/[7]),
  ``/dr_spaam_detections`` (PoseArray in the laser frame, positions only, like DR-SPAAM);
* its "physical" pedestrians are the simulator's (:class:`~sb3_irrl.robot.hybrid.VirtualCrowd`: sampled as
  CrowdNav's circle crossing on the shuttle circle, moved by the simulator's SFM/ORCA models every time step and
  interpolated in between); each one, on reaching its goal, turns around and crosses again.

Run: ``python -m sb3_irrl.robot.sim_robot --config robot.yaml`` (``--command-log FILE`` appends every received
command as ``wall_time vx vy wz``, for latency measurements).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_irrl.robot.hybrid import rotation

__all__ = ["TRACK_ID_BASE", "DifferentialBase", "MecanumBase", "main"]


#: ids of the simulated tracker's people (index + this), apart from the ids the environment's own tracker counts
TRACK_ID_BASE = 100


class MecanumBase:
    """Holonomic base kinematics: body velocity follows the command under acceleration limits.

    :param x: map x, m
    :param y: map y, m
    :param yaw: heading, rad
    :param max_accel: planar acceleration limit, m/s^2
    :param max_angular_accel: rad/s^2
    """

    def __init__(self, x: float, y: float, yaw: float, max_accel: float, max_angular_accel: float) -> None:
        self.x, self.y, self.yaw = x, y, yaw
        self.vx = self.vy = self.wz = 0.0
        self.max_accel = max_accel
        self.max_angular_accel = max_angular_accel

    def step(self, command: tuple[float, float, float], dt: float) -> None:
        """Advance ``dt`` seconds toward ``command`` = body ``(vx, vy, wz)``."""
        cx, cy, cw = command
        dvx, dvy = cx - self.vx, cy - self.vy
        dv = math.hypot(dvx, dvy)
        max_dv = self.max_accel * dt
        if dv > max_dv:
            dvx, dvy = dvx * max_dv / dv, dvy * max_dv / dv
        self.vx += dvx
        self.vy += dvy
        max_dw = self.max_angular_accel * dt
        self.wz += max(-max_dw, min(max_dw, cw - self.wz))
        # integrate at the mid-step heading
        yaw_mid = self.yaw + 0.5 * self.wz * dt
        c, s = math.cos(yaw_mid), math.sin(yaw_mid)
        self.x += (c * self.vx - s * self.vy) * dt
        self.y += (s * self.vx + c * self.vy) * dt
        self.yaw = (self.yaw + self.wz * dt + math.pi) % (2.0 * math.pi) - math.pi

    @property
    def map_velocity(self) -> np.ndarray:
        """Planar velocity in the map frame."""
        return rotation(self.yaw) @ np.array([self.vx, self.vy])


class DifferentialBase(MecanumBase):
    """A differential-drive (unicycle) base: as :class:`MecanumBase`, but the sideways command is dropped, as the
    wheels cannot execute it."""

    def step(self, command: tuple[float, float, float], dt: float) -> None:
        """Advance ``dt`` seconds toward ``command`` = body ``(vx, ignored vy, wz)``."""
        super().step((command[0], 0.0, command[2]), dt)


def __getattr__(name: str) -> Any:
    if name == "SimRobotNode":  # the ROS node needs rclpy; the bases above do not
        from sb3_irrl.robot.sim_robot_node import SimRobotNode

        return SimRobotNode
    raise AttributeError(f"module 'sb3_irrl.robot.sim_robot' has no attribute {name!r}")


def main(args: Sequence[str] | None = None) -> int:
    """Run the simulated robot until SIGINT/SIGTERM (``python -m sb3_irrl.robot.sim_robot [--config FILE]
    [--command-log FILE] [--ros-args ...]``); see :func:`sb3_irrl.robot.sim_robot_node.main`."""
    from sb3_irrl.robot.sim_robot_node import main as node_main

    return node_main(args)


if __name__ == "__main__":
    sys.exit(main())
