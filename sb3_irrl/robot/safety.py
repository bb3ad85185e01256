"""The safety gate between the learner and the robot's ``/cmd_vel``.

The learner never publishes ``/cmd_vel`` itself: it sends *requests* (``/irrl/cmd_request``, TwistStamped, body
frame) and the gate decides, at a fixed rate and on every request, what reaches the base:

* zero velocity while any required input (``/mcl_pose``, ``/odom``, ``/dr_spaam_detections``) is stale, judged by
  *receipt* time in the gate's own clock (emcl2 stamps its transforms in the future; header stamps are not
  trusted), or was never received; an implausible message (NaN/inf, a pose outside the arena:
  :mod:`sb3_irrl.robot.validation`) is rejected, counted in the status, and does not count as received;
* zero velocity when no request arrived for ``command_timeout`` (the watchdog: a stalled or killed learner),
  latched: requests that resume afterwards are refused until zero has been requested for ``rearm_hold`` (the
  environment's reset does that; a learner waking up mid-episode never drives on);
* zero velocity for a NaN/inf request;
* zero velocity until ``/cmd_vel`` has a subscriber (the node that records the bags does not count);
* zero velocity while a detected person is within ``proximity_stop`` (optional);
* otherwise the request, with the planar speed clipped to ``max_speed``, ``|angular.z|`` to ``max_angular``,
  and the change since the last published command limited by ``max_accel`` / ``max_angular_accel``;
* zero velocity, published ``stop_repeats`` times, on SIGINT/SIGTERM, on an exception and on close.

Safety stops are immediate (not ramped): the base's own deceleration applies. Run as its own process
(``python -m sb3_irrl.robot.safety --config robot.yaml``; the environment starts it so by default, with the
parent-death signal set, so a killed learner also stops the robot at once) or inside the learner's process
(:class:`~sb3_irrl.robot.safety_node.SafetyNode`, an rclpy ``Node``, on any executor).

:class:`SafetyGate` is the decision logic alone (no ROS), tested directly.
"""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sb3_irrl.common.process import set_parent_death_signal
from sb3_irrl.robot.config import SafetyConfig

__all__ = ["GateOutput", "SafetyGate", "main", "set_parent_death_signal"]


@dataclass
class GateOutput:
    """What the gate publishes now.

    :param vx: forward velocity, m/s
    :param vy: leftward velocity, m/s
    :param wz: yaw rate, rad/s
    :param moving: whether the request passed every check
    :param reason: ``"ok"`` or why the output is zero
    """

    vx: float
    vy: float
    wz: float
    moving: bool
    reason: str


class SafetyGate:
    """Decision logic of the gate (pure Python, clock passed in; see the module docstring).

    :param config: the safety settings
    """

    def __init__(self, config: SafetyConfig) -> None:
        self.config = config
        self._lock = threading.Lock()
        self._last_input: dict[str, float] = {}
        self._request: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._request_time: float | None = None
        self._request_invalid = False
        self._nearest_person = math.inf
        self._last_out = (0.0, 0.0, 0.0)
        self._last_out_time: float | None = None
        self._stopped_reason: str | None = None
        self.invalid_requests = 0
        #: the watchdog fired: zero until the learner has requested zero for ``rearm_hold`` (a fresh reset)
        self._watchdog_latched = False
        self._zero_since: float | None = None

    # ------------------------------------------------------------------ inputs
    def input_received(self, name: str, now: float) -> None:
        """Record the receipt time of a message on input ``name`` (``pose``, ``odom``, ``detections``)."""
        with self._lock:
            self._last_input[name] = now

    def nearest_person(self, distance: float) -> None:
        """Distance from the laser to the nearest detected person in the latest frame (for ``proximity_stop``)."""
        with self._lock:
            self._nearest_person = distance

    def request(self, vx: float, vy: float, wz: float, now: float) -> None:
        """A velocity request from the learner (body frame). NaN/inf requests stop the robot."""
        with self._lock:
            self._request_time = now
            if all(math.isfinite(v) for v in (vx, vy, wz)):
                self._request = (float(vx), float(vy), float(wz))
                self._request_invalid = False
                if vx == 0.0 and vy == 0.0 and wz == 0.0:
                    if self._zero_since is None:
                        self._zero_since = now
                else:
                    self._zero_since = None
            else:
                self._zero_since = None
                self._request = (0.0, 0.0, 0.0)
                self._request_invalid = True
                self.invalid_requests += 1

    def stop(self, reason: str = "stopped") -> None:
        """Latch zero output for good (close, signals, exceptions)."""
        with self._lock:
            self._stopped_reason = reason

    # ------------------------------------------------------------------ decision
    def stale_inputs(self, now: float) -> list[str]:
        """Required inputs that were never received or are older than their timeout."""
        with self._lock:
            return self._stale(now)

    def _stale(self, now: float) -> list[str]:
        stale = []
        for name in self.config.required_inputs:
            last = self._last_input.get(name)
            if last is None or now - last > self.config.input_timeouts[name]:
                stale.append(name)
        return stale

    def output(self, now: float, has_subscriber: bool) -> GateOutput:
        """The command to publish at time ``now`` (also remembered for the acceleration limit)."""
        with self._lock:
            reason = self._check(now, has_subscriber)
            if reason != "ok":
                out = GateOutput(0.0, 0.0, 0.0, False, reason)
            else:
                out = self._limited(now)
            self._last_out = (out.vx, out.vy, out.wz)
            self._last_out_time = now
            return out

    def _check(self, now: float, has_subscriber: bool) -> str:
        cfg = self.config
        if self._stopped_reason is not None:
            return self._stopped_reason
        if cfg.require_subscriber and not has_subscriber:
            return "no subscriber on the command topic"
        stale = self._stale(now)
        if stale:
            return "stale inputs: " + ", ".join(stale)
        if self._request_time is None:
            return "no request yet"
        if now - self._request_time > cfg.command_timeout:
            self._watchdog_latched = True
            return f"watchdog: no request for {now - self._request_time:.2f} s"
        if self._watchdog_latched:
            # a learner waking up mid-episode must not drive on: only a reset (zero held) re-arms the gate
            if self._zero_since is None or now - self._zero_since < cfg.rearm_hold:
                return f"watchdog latched: request zero for {cfg.rearm_hold} s to re-arm"
            self._watchdog_latched = False
        if self._request_invalid:
            return "invalid (NaN/inf) request"
        if cfg.proximity_stop > 0 and self._nearest_person < cfg.proximity_stop:
            return f"person within {self._nearest_person:.2f} m"
        return "ok"

    def _limited(self, now: float) -> GateOutput:
        cfg = self.config
        vx, vy, wz = self._request
        speed = math.hypot(vx, vy)
        if speed > cfg.max_speed:
            vx, vy = vx * cfg.max_speed / speed, vy * cfg.max_speed / speed
        wz = max(-cfg.max_angular, min(cfg.max_angular, wz))
        # acceleration limit relative to the last published command; a long pause allows at most one loop period
        period = 1.0 / cfg.rate_hz
        dt = period if self._last_out_time is None else min(max(now - self._last_out_time, 0.0), period)
        lx, ly, lw = self._last_out
        dvx, dvy = vx - lx, vy - ly
        dv = math.hypot(dvx, dvy)
        max_dv = cfg.max_accel * dt
        if dv > max_dv:
            vx, vy = lx + dvx * max_dv / dv, ly + dvy * max_dv / dv
        max_dw = cfg.max_angular_accel * dt
        wz = lw + max(-max_dw, min(max_dw, wz - lw))
        return GateOutput(vx, vy, wz, True, "ok")


def __getattr__(name: str) -> Any:
    if name == "SafetyNode":  # the ROS node needs rclpy; the gate's logic above does not
        from sb3_irrl.robot.safety_node import SafetyNode

        return SafetyNode
    raise AttributeError(f"module 'sb3_irrl.robot.safety' has no attribute {name!r}")


def main(args: Sequence[str] | None = None) -> int:
    """Run the gate as a process until SIGINT/SIGTERM (``python -m sb3_irrl.robot.safety [--config FILE]
    [--ros-args ...]``); see :func:`sb3_irrl.robot.safety_node.main`."""
    from sb3_irrl.robot.safety_node import main as node_main

    return node_main(args)


if __name__ == "__main__":
    sys.exit(main())
