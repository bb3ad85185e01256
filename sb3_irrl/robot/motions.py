"""The robot's motions between episodes (:class:`~sb3_irrl.robot.ros_env.RosCrowdNavEnv`'s reset): hold still until
ready, drive slowly back to the start pausing near people, turn to face the goal."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sb3_irrl.robot.config import RobotConfig
from sb3_irrl.robot.hybrid import rotation, wrap_angle

__all__ = ["ResetMotions"]


class ResetMotions:
    """The reset motions of the robot environment, over its velocity requests and input snapshots."""

    config: RobotConfig
    _robot_pos: np.ndarray
    _robot_yaw: float

    def _send(self, vx: float, vy: float, wz: float = 0.0) -> None:
        raise NotImplementedError

    def _snapshot(self, now: float) -> dict[str, Any]:
        raise NotImplementedError

    def _stale(self, snap: dict[str, Any]) -> list[str]:
        raise NotImplementedError

    def _update_robot(self, snap: dict[str, Any]) -> None:
        raise NotImplementedError

    def _pedestrians(self, snap: dict[str, Any]) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _check_safety_process(self) -> None:
        raise NotImplementedError

    def _hold(self, duration: float, command: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        end = time.monotonic() + duration
        period = 1.0 / self.config.safety.rate_hz
        while True:
            self._send(*command)
            remaining = end - time.monotonic()
            if remaining <= 0:
                return
            time.sleep(min(period, remaining))

    def wait_ready(self, timeout: float | None = None) -> dict[str, Any]:
        """Hold the robot still until every required input is fresh and the gate reports it would move.

        :param timeout: seconds (default ``episode.reset_timeout``)
        :return: the input snapshot
        :raises RuntimeError: naming what is missing when ``timeout`` passes
        """
        timeout = self.config.episode.reset_timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while True:
            self._check_safety_process()
            self._hold(1.0 / self.config.safety.rate_hz)
            now = time.monotonic()
            snap = self._snapshot(now)
            stale = self._stale(snap)
            gate_ok = snap["safety"].get("reason") == "ok" and snap["safety_age"] < 1.0
            if not stale and snap["pose"] is not None and gate_ok:
                return snap
            if now > deadline:
                missing = [f"stale inputs {stale}" if stale else "", "" if snap["pose"] is not None else "no pose yet"]
                missing += [
                    f"{name} refused: {snap['last_rejection'][name]}" for name in stale if name in snap["last_rejection"]
                ]
                missing.append("" if gate_ok else f"safety gate: {snap['safety'].get('reason', 'no status')}")
                reasons = "; ".join(m for m in missing if m)
                raise RuntimeError(f"robot not ready after {timeout:.1f} s: {reasons}")

    def _drive_to(self, target: np.ndarray, deadline: float) -> None:
        """Drive slowly (``reset_speed``) to ``target``, pausing while a person is within ``reset_pause_distance``."""
        ep = self.config.episode
        period = 1.0 / self.config.safety.rate_hz
        while True:
            snap = self._snapshot(time.monotonic())
            self._update_robot(snap)
            offset = target - self._robot_pos
            distance = float(np.hypot(*offset))
            if distance < 0.5 * ep.start_tolerance:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"reset: could not return to the start {target.tolist()} (still {distance:.2f} m away)")
            _, positions, _, _ = self._pedestrians(snap)
            near = len(positions) and float(np.min(np.hypot(*(positions - self._robot_pos).T))) < ep.reset_pause_distance
            if near:
                self._send(0.0, 0.0, 0.0)
            else:
                speed = min(ep.reset_speed, distance)
                vx, vy = (offset / distance * speed) @ rotation(self._robot_yaw)
                self._send(float(vx), float(vy), 0.0)
            time.sleep(period)

    def _turn_to(self, heading: float, deadline: float) -> None:
        ep = self.config.episode
        period = 1.0 / self.config.safety.rate_hz
        max_w = self.config.safety.max_angular
        while True:
            snap = self._snapshot(time.monotonic())
            self._update_robot(snap)
            error = wrap_angle(heading - self._robot_yaw)
            if abs(error) < ep.heading_tolerance:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"reset: could not turn to face the goal (heading error {error:.2f} rad)")
            self._send(0.0, 0.0, float(np.clip(2.0 * error, -max_w, max_w)))
            time.sleep(period)
