"""What the robot environment knows of the scene (:class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv`'s state): the
robot's pose and velocity from the inputs, the pedestrians (virtual and detected), the observation built from
them, the RViz2 markers, and the control-latency statistics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sb3_irrl.envs.task import CrowdNavTask
from sb3_irrl.robot.config import RobotConfig
from sb3_irrl.robot.hybrid import ShuttleFrame, VirtualCrowd, merge_humans, rotation

__all__ = ["Scene"]


class Scene:
    """The scene part of the robot environment, over its input snapshots (a mixin of the environment)."""

    config: RobotConfig
    task: CrowdNavTask
    crowd: VirtualCrowd
    bridge: Any
    goal: np.ndarray
    max_humans: int
    _robot_pos: np.ndarray
    _robot_yaw: float
    _robot_vel: np.ndarray
    _executed: np.ndarray
    _prev_rel: dict[Any, np.ndarray]
    latencies: list[float]
    tick_errors: list[float]
    late_steps: int

    def _warm_up(self) -> None:
        """One throwaway step of the virtual crowd: the pedestrian models compile (numba) now, not in the first
        step, where the time would count against the watchdog."""
        if self.crowd.n_humans == 0:
            return
        start, goal = self.config.episode.shuttle_points
        self.crowd.reset(ShuttleFrame((start[0], start[1]), (goal[0], goal[1])), seed=0)
        self.crowd.choose_velocities(np.asarray(start, dtype=np.float64), np.zeros(2))
        self.crowd.clear()

    # ------------------------------------------------------------------ state
    def _stale(self, snap: dict[str, Any]) -> list[str]:
        s = self.config.safety
        return [name for name in s.required_inputs if snap["ages"][name] > s.input_timeouts[name]]

    def _update_robot(self, snap: dict[str, Any]) -> None:
        if snap["pose"] is not None:
            x, y, yaw = snap["pose"]
            self._robot_pos = np.array([x, y])
            self._robot_yaw = yaw
        if self.config.episode.velocity_source == "odom":
            vx, vy, _ = snap["twist"]
            self._robot_vel = rotation(self._robot_yaw) @ np.array([vx, vy])
        else:
            self._robot_vel = rotation(self._robot_yaw) @ self._executed

    def _pedestrians(self, snap: dict[str, Any]) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray]:
        """Keys, map positions, velocities and radii of every pedestrian (virtual, then detected)."""
        keys: list[Any] = [("v", i) for i in range(self.crowd.count)]
        positions = [self.crowd.positions]
        velocities = [self.crowd.velocities]
        radii = [self.crowd.radii]
        if self.config.hybrid.use_detections:
            keys += [("d", i) for i in snap["track_ids"]]
            positions.append(snap["track_positions"])
            velocities.append(snap["track_velocities"])
            radii.append(np.full(len(snap["track_ids"]), self.config.hybrid.detection_radius))
        return keys, np.concatenate(positions).reshape(-1, 2), np.concatenate(velocities).reshape(-1, 2), np.concatenate(radii)

    def _observation(self, snap: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        keys, positions, velocities, _ = self._pedestrians(snap)
        humans, mask, kept = merge_humans(
            self._robot_pos, self._robot_yaw, self._robot_vel, positions, velocities, self.max_humans
        )
        to_body = rotation(self._robot_yaw)
        gx, gy = (self.goal - self._robot_pos) @ to_body
        if self.config.episode.velocity_source == "odom":
            vx, vy = snap["twist"][0], snap["twist"][1]
        else:
            vx, vy = float(self._executed[0]), float(self._executed[1])
        robot = np.array([gx, gy, math.atan2(gy, gx), vx, vy], dtype=np.float32)
        n_virtual = self.crowd.count
        info = {
            "n_virtual": n_virtual,
            "n_detected": len(keys) - n_virtual,
            "n_humans_dropped": max(len(keys) - len(kept), 0),
        }
        return {"robot": robot, "humans": humans, "mask": mask}, info

    def _publish_markers(self, snap: dict[str, Any]) -> None:
        robot = (float(self._robot_pos[0]), float(self._robot_pos[1]), self._robot_yaw) if snap["pose"] is not None else None
        self.bridge.publish_markers(
            robot,
            self.task.robot_radius,
            self.crowd.positions,
            self.crowd.radii.tolist(),
            snap["track_positions"] if self.config.hybrid.use_detections else np.zeros((0, 2)),
            (float(self.goal[0]), float(self.goal[1])),
        )

    def _remember_relative(self, snap: dict[str, Any]) -> None:
        keys, positions, _, _ = self._pedestrians(snap)
        self._prev_rel = {k: p - self._robot_pos for k, p in zip(keys, positions)}

    # ------------------------------------------------------------------ statistics
    def latency_stats(self) -> dict[str, float]:
        """p50/p99/max of the control latency (previous observation -> command), late steps, and the p99 of
        the tick error (how late the step's observation came after its deadline), seconds."""
        if not self.latencies:
            return {"n": 0}
        values = np.asarray(self.latencies)
        ticks = np.asarray(self.tick_errors) if self.tick_errors else np.zeros(1)
        return {
            "n": len(values),
            "p50": float(np.percentile(values, 50)),
            "p99": float(np.percentile(values, 99)),
            "max": float(values.max()),
            "late_steps": int(self.late_steps),
            "tick_error_p99": float(np.percentile(ticks, 99)),
        }
