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
* zero velocity until ``/cmd_vel`` has a subscriber;
* zero velocity while a detected person is within ``proximity_stop`` (optional);
* otherwise the request, with the planar speed clipped to ``max_speed``, ``|angular.z|`` to ``max_angular``,
  and the change since the last published command limited by ``max_accel`` / ``max_angular_accel``;
* zero velocity, published ``stop_repeats`` times, on SIGINT/SIGTERM, on an exception and on close.

Safety stops are immediate (not ramped): the base's own deceleration applies. Run as its own process
(``python -m sb3_irrl.robot.safety --config robot.yaml``; the environment starts it so by default, with the
parent-death signal set, so a killed learner also stops the robot at once) or inside the learner's process
(:class:`SafetyNode` on any executor).

:class:`SafetyGate` is the decision logic alone (no ROS), tested directly.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_irrl.common.process import set_parent_death_signal
from sb3_irrl.robot.config import RobotConfig, SafetyConfig
from sb3_irrl.robot.inputs import read_input, received_at
from sb3_irrl.robot.validation import InputLimits

__all__ = ["GateOutput", "SafetyGate", "SafetyNode", "main", "set_parent_death_signal"]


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


class SafetyNode:
    """The gate as a ROS 2 node: subscribes the inputs and the requests, publishes ``/cmd_vel`` and a status.

    :param config: the robot configuration
    :param node: an existing rclpy node to attach to (None = create one named ``<node_name>_safety``)
    :param clock: monotonic clock (tests may pass their own)
    """

    def __init__(self, config: RobotConfig, node: Any = None, clock: Callable[[], float] = time.monotonic) -> None:
        from geometry_msgs.msg import PoseWithCovarianceStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from std_msgs.msg import String

        from sb3_irrl.robot import ros_io

        self.config = config
        self.clock = clock
        self._ros_io = ros_io
        self.gate = SafetyGate(config.safety)
        self._own_node = node is None
        if node is None:
            import rclpy

            node = rclpy.create_node(f"{config.node_name}_safety")
        self.node = node
        topics = config.topics
        self._cmd_pub, self._make_cmd = ros_io.command_publisher(node, config)
        self._status_pub = node.create_publisher(String, topics.safety_status.name, ros_io.qos(topics.safety_status))
        self._String = String
        self.limits = InputLimits.from_config(config)
        #: messages rejected by the plausibility checks, per input (they do not count as received)
        self.rejected: dict[str, int] = {"pose": 0, "odom": 0, "detections": 0}
        node.create_subscription(PoseWithCovarianceStamped, topics.pose.name, self._on_pose, ros_io.qos(topics.pose))
        node.create_subscription(Odometry, topics.odom.name, self._on_odom, ros_io.qos(topics.odom))
        node.create_subscription(
            ros_io.detections_message_type(config), topics.detections.name, self._on_detections, ros_io.qos(topics.detections)
        )
        node.create_subscription(TwistStamped, topics.cmd_request.name, self._on_request, ros_io.qos(topics.cmd_request))
        self._timer = node.create_timer(1.0 / config.safety.rate_hz, self._tick)
        self._publish_lock = threading.Lock()
        self._last_reason = ""
        self._last_status_time = -math.inf
        self.published = 0
        self.last_output = GateOutput(0.0, 0.0, 0.0, False, "not started")
        self._closed = False

    def _reject(self, name: str, reason: str) -> None:
        self.rejected[name] += 1
        self.node.get_logger().warning(f"rejected {name} message #{self.rejected[name]}: {reason}", throttle_duration_sec=1.0)

    def _accept(self, name: str, msg: Any) -> Any:
        """The value of an acceptable message, recorded as received (by its stamp where older); None otherwise."""
        now = self.clock()
        value, reason = read_input(name, msg, self.config, self.limits)
        if reason is not None:
            self._reject(name, reason)
            return None
        received, _ = received_at(self.node, msg, now, self.config.safety.use_header_stamps)
        self.gate.input_received(name, received)
        return value

    def _on_pose(self, msg: Any) -> None:
        self._accept("pose", msg)

    def _on_odom(self, msg: Any) -> None:
        self._accept("odom", msg)

    def _on_detections(self, msg: Any) -> None:
        people = self._accept("detections", msg)
        if people is not None and self.config.safety.proximity_stop > 0:
            points = people.points
            # distance from the laser (a map-frame detection has no laser to measure from: it is not used)
            in_laser = msg.header.frame_id != self.config.frames.map
            self.gate.nearest_person(
                float(np.hypot(points[:, 0], points[:, 1]).min()) if in_laser and len(points) else math.inf
            )

    def _on_request(self, msg: Any) -> None:
        self.request(msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z)

    def request(self, vx: float, vy: float, wz: float) -> None:
        """A velocity request (body frame), from a subscription or directly from the learner's thread."""
        self.gate.request(vx, vy, wz, self.clock())
        self._publish()

    def _tick(self) -> None:
        self._publish()

    def has_subscriber(self) -> bool:
        """Whether ``/cmd_vel`` has at least one subscriber."""
        return bool(self._cmd_pub.get_subscription_count() > 0)

    def _publish(self) -> None:
        with self._publish_lock:
            if self._closed:
                return
            now = self.clock()
            out = self.gate.output(now, self.has_subscriber())
            self._cmd_pub.publish(self._make_cmd(out.vx, out.vy, out.wz))
            self.published += 1
            self.last_output = out
            if out.reason != self._last_reason or now - self._last_status_time > 0.5:
                status = {
                    "moving": out.moving,
                    "reason": out.reason,
                    "command": [out.vx, out.vy, out.wz],
                    "invalid_requests": self.gate.invalid_requests,
                    "rejected_inputs": dict(self.rejected),
                }
                self._status_pub.publish(self._String(data=json.dumps(status)))
                self._last_reason = out.reason
                self._last_status_time = now

    def stop(self, reason: str = "stopped", repeats: int | None = None) -> None:
        """Latch zero and publish it ``repeats`` times (default ``safety.stop_repeats``), 10 ms apart."""
        self.gate.stop(reason)
        repeats = self.config.safety.stop_repeats if repeats is None else repeats
        with self._publish_lock:
            if self._closed:
                return
            for i in range(max(repeats, 1)):
                self._cmd_pub.publish(self._make_cmd(0.0, 0.0, 0.0))
                if i + 1 < repeats:
                    time.sleep(0.01)
            self.last_output = GateOutput(0.0, 0.0, 0.0, False, reason)

    def close(self, reason: str = "closed") -> None:
        """Stop (zero published, ``reason`` latched), then release the ROS entities."""
        if self._closed:
            return
        self.stop(reason)
        with self._publish_lock:
            self._closed = True
        try:
            self._timer.cancel()
            if self._own_node:
                self.node.destroy_node()
        except Exception:  # pragma: no cover - shutdown races
            pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the gate as a process until SIGINT/SIGTERM (``python -m sb3_irrl.robot.safety``)."""
    from sb3_irrl.robot.node_process import node_parser, run_node

    args = node_parser("sb3_irrl safety gate: learner requests -> /cmd_vel").parse_args(argv)
    return run_node(args, SafetyNode, "safety gate ready")


if __name__ == "__main__":
    sys.exit(main())
